# One semantic occupancy frame of the robot's local grid, observed or forecast by occwm.
# header.frame_id: the world frame the poses map into; header.stamp: when it was observed (a
# forecast carries the stamp of the frame it was forecast from).
std_msgs/Header header
uint32[3] dims                # X Y Z voxels: 60 60 36 for the shipped models
float32 voxel_size            # metres: 0.08
FramePose pose                # the frame's camera and grid poses; an observed frame's camera
                              # pose may instead come from tf (the node's ~use_tf)
uint8[] labels                # X*Y*Z, index (x * Y + y) * Z + z: classes 0..K-1, 255 unknown
uint8[] in_view               # optional: empty, or one 0/1 byte per voxel (1 = in the camera view)
