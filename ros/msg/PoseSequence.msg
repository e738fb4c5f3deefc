# Planned future poses: one = the next frame (next-state), k = a k-step rollout.
std_msgs/Header header
FramePose[] poses
