#pragma once
// Floor plans and the structural part of the world volume (floor, walls, ceiling, doors,
// windows).
#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

// A rectangular or L-shaped room of the given type: sides 3-8 m (by type), ceiling 2.4-3.2 m,
// walls 0.24 m, 1-2 doors each opening onto a small closed annex, 0-3 windows on walls without
// doors.
Room build_room(Rng& rng, RoomType type);

// The boundary of a union of axis-aligned boxes on the voxel lattice, as maximal straight
// segments with inward normals.
std::vector<WallSegment> boundary_segments(const std::vector<Box2>& rects);

// The world label volume holding the room structure: floor slab below z = 0, ceiling slab above
// the room height, walls around the main room and the annexes, doorways open up to the door
// height and windows labelled in their wall. Everything else is empty (0). `voxel` is the
// volume's voxel size; 0.08 m divided by a whole number (the scene volumes use 0.04 m).
LabelVolume rasterise_structure(const Room& room, double voxel = static_cast<double>(kVoxelSize));

}  // namespace occwm::synth
