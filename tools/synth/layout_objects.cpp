#include "layout_objects.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace occwm::synth::layout {

void scatter_objects(Planner& P) {
  Rng& rng = P.rng();
  const std::size_t hosts = P.items().size();
  for (std::size_t h = 0; h < hosts; ++h) {
    const std::string kind = P.items()[h].kind;
    const std::size_t ns = P.items()[h].surfaces.size();
    for (std::size_t s = 0; s < ns; ++s) {
      const Surface surf = P.items()[h].surfaces[s];
      const double area = 4.0 * surf.area.half.x() * surf.area.half.y();
      std::string where = "table";
      double density = 2.5;  // objects per m^2
      if (kind == "bookshelf") {
        where = "shelf";
        density = 9.0;
      } else if (kind == "desk") {
        where = "desk";
        density = 4.0;
      } else if (kind == "counter") {
        where = "counter";
        density = 3.5;
      } else if (kind == "nightstand" || kind == "side_table") {
        where = "nightstand";
        density = 6.0;
      } else if (kind == "wardrobe" || kind == "fridge" || kind == "china_cabinet") {
        density = 0.8;
        where = "shelf";
      } else if (kind == "coffee_table" || kind.find("table") != std::string::npos) {
        density = 2.5;
      } else {
        density = 3.0;
      }
      const double mean = 1.5 * density * area;
      const int n =
          std::max(0, static_cast<int>(std::floor(mean * rng.uniform(0.4, 1.6) + rng.uniform())));
      for (int i = 0; i < n; ++i) {
        Model m = make_small_object(rng, where);
        P.try_on_surface(static_cast<int>(h), s, m);
      }
    }
  }
  const int floor_objects = rng.uniform_int(2, 3 + static_cast<int>(P.room().area() / 4.0));
  for (int i = 0; i < floor_objects; ++i) {
    const bool near_wall = rng.chance(0.75);
    P.try_floor(make_small_object(rng, "floor"), near_wall, 10);
  }
}

}  // namespace occwm::synth::layout
