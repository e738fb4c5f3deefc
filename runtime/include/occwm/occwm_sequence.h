/* Reading .occseq sequence files from C (the embedding example's stand-in for a sensor stream).
 * The file is read and verified once at open (that allocates); frame access afterwards copies
 * nothing and allocates nothing: the labels pointer points into the opened sequence.
 */
#ifndef OCCWM_OCCWM_SEQUENCE_H_
#define OCCWM_OCCWM_SEQUENCE_H_

#include <stddef.h>
#include <stdint.h>

#include "occwm/occwm.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct occwm_sequence occwm_sequence;

/* On failure *out is NULL and, if error is not NULL, the message is written there (truncated to
 * error_size - 1 characters). */
occwm_status occwm_sequence_open(const char* path, occwm_sequence** out, char* error,
                                 size_t error_size);
void occwm_sequence_free(occwm_sequence* seq); /* NULL is a no-op */
int32_t occwm_sequence_frame_count(const occwm_sequence* seq);
size_t occwm_sequence_voxel_count(const occwm_sequence* seq);
/* Frame `index` (0-based, file order): its labels (voxel_count values, valid until
 * occwm_sequence_free) and its pose. OCCWM_OUT_OF_RANGE for a bad index. */
occwm_status occwm_sequence_frame(const occwm_sequence* seq, int32_t index, const uint8_t** labels,
                                  occwm_pose* pose);

#ifdef __cplusplus
}
#endif

#endif /* OCCWM_OCCWM_SEQUENCE_H_ */
