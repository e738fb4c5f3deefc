/* The example in the opening comment of occwm/occwm.h, compiled as it stands (runtime.cmake cuts
 * its lines into c_header_example.inc at configure time) and run on the shipped default model:
 * one frame of empty space observed at the identity pose, one forecast there. Exits 0 when no
 * call failed. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "occwm/occwm.h"

static uint8_t labels[60 * 60 * 36], out[60 * 60 * 36];

int main(void) {
  occwm_pose pose, next_pose;
  memset(&pose, 0, sizeof pose);
  for (int i = 0; i < 4; ++i) pose.cam_to_world[i * 5] = pose.grid_to_world[i * 5] = 1.0;
  next_pose = pose;
  {
#include "c_header_example.inc"
  }
  if (occwm_last_error()[0] != '\0') {
    printf("a call failed: %s\n", occwm_last_error());
    return 1;
  }
  return 0;
}
