# The pose of one frame, as occwm::FramePose: row-major 4x4 rigid transforms (metres).
# cam_to_world: OpenCV camera axes (x right, y down, z forward); grid_to_world: the voxel grid's
# frame (voxel (i, j, k) centred at ((i + 0.5) s, (j + 0.5) s, (k + 0.5) s)) to the world.
float64[16] cam_to_world
float64[16] grid_to_world
