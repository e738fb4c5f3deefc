#pragma once
// The parts library: furniture and small objects built from boxes and cylinders with
// real-world sizes (real-data-facts.md lists the references).
//
// A Model lives in its own frame: footprint centred on the origin, width along x, depth along
// y, the front (where one sits, the doors, the screen) facing +y, standing on z = 0.
// place() puts it in the world.
#include <string>
#include <vector>

#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"

namespace occwm::synth {

struct Model {
  std::string kind;
  std::uint8_t label = 0;
  double width = 0, depth = 0, height = 0;
  std::vector<Part> parts;        // model frame
  std::vector<Surface> surfaces;  // model frame
};

// Model frame -> world: rotate by yaw about z, move to centre, lift to z_base.
Item place(const Model& m, const Eigen::Vector2d& centre, double yaw, double z_base = 0.0);

// Yaw that turns a model's front (+y) towards the unit direction `front`.
double yaw_facing(const Eigen::Vector2d& front);

// Seating.
Model make_chair(Rng& rng);         // dining / side chair: 4 legs, seat, back
Model make_office_chair(Rng& rng);  // swivel base, column, seat, back, arms
Model make_armchair(Rng& rng);      // upholstered, labelled chair
Model make_sofa(Rng& rng, double width);
Model make_bed(Rng& rng, bool double_bed);

// Tables (top + legs). Dining and meeting tables take their size from the caller.
Model make_table(Rng& rng, const std::string& kind, double width, double depth, double height);
Model make_round_table(Rng& rng, double diameter);
Model make_coffee_table(Rng& rng);
Model make_side_table(Rng& rng);
Model make_desk(Rng& rng);

// Screens (class tvs).
Model make_tv(Rng& rng, bool with_foot);
Model make_monitor(Rng& rng);

// Storage (class furniture).
Model make_cabinet(Rng& rng, const std::string& kind, double width, double depth, double height);
Model make_wardrobe(Rng& rng);
Model make_dresser(Rng& rng);
Model make_nightstand(Rng& rng);
Model make_bookshelf(Rng& rng, double max_width);
Model make_tv_stand(Rng& rng);
Model make_counter(Rng& rng, double length);
Model make_upper_cabinet(double length);
Model make_fridge(Rng& rng);

// Small things (class objects). `where` picks a plausible mix: "table", "desk", "shelf",
// "counter", "nightstand", "floor".
Model make_small_object(Rng& rng, const std::string& where);
Model make_plant(Rng& rng, bool on_floor);
Model make_floor_lamp(Rng& rng);

}  // namespace occwm::synth
