/* The C API header compiles as C (C11) and its entry points link from C. */
#include "occwm/occwm.h"

int occwm_test_c_header_smoke(void) {
  occwm_session_params p;
  occwm_forecast f = {0};
  occwm_model* m = 0;
  occwm_session_params_default(&p);
  if (p.struct_size != sizeof(occwm_session_params) || p.threads != 1) return 1;
  if (occwm_model_load(0, &m) != OCCWM_INVALID_ARGUMENT || m != 0) return 2;
  if (occwm_session_predict(0, 0, &f) != OCCWM_INVALID_ARGUMENT) return 3;
  if (occwm_api_version() != OCCWM_API_VERSION) return 4;
  if (occwm_session_restore_snapshot(0, "x.occsnap") != OCCWM_INVALID_ARGUMENT) return 6;
  return occwm_last_error()[0] == '\0' ? 5 : 0;
}
