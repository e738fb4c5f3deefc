# Tests of the application layer: the benchmark harness (tools/bench), `occwm predict`,
# `occwm eval --model`, `occwm bench` and the C embedding example, on the converted golden-weight
# models of the fixture occwm_test_models (tests/cpp/model_file.cmake) and a short synthetic split.
occwm_gtest(test_bench_tools test_bench_tools.cpp)
target_link_libraries(test_bench_tools PRIVATE occwm::bench)

set(_apps_data ${CMAKE_CURRENT_BINARY_DIR}/apps_data)
set(_apps_models ${OCCWM_TEST_MODELS_DIR})
set(_apps_seq ${_apps_data}/val/scene_0004.occseq)
add_test(NAME apps_make_data
  COMMAND $<TARGET_FILE:occwm> synth --split tiny --seed 3 --frames 30 --out ${_apps_data} --quiet)
set_tests_properties(apps_make_data PROPERTIES FIXTURES_SETUP occwm_apps_data LABELS cli)

set(_apps_run_cli ${PROJECT_SOURCE_DIR}/tests/cli/run_cli.cmake)
function(occwm_apps_test name expect regex args)
  add_test(NAME ${name}
    COMMAND ${CMAKE_COMMAND} -DOCCWM=$<TARGET_FILE:occwm> "-DARGS=${args}" -DEXPECT=${expect}
      "-DREGEX=${regex}" ${ARGN} -P ${_apps_run_cli}
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED "occwm_apps_data;occwm_test_models"
    LABELS cli TIMEOUT 600)
endfunction()

set(_m ${_apps_models}/small-roboocc.occwm)
occwm_apps_test(apps_predict_next ok "predict: median .* ms per forecast over 16.*forecasts: "
  "predict|--model|${_m}|--sequence|${_apps_seq}|--out|apps_pred"
  -DOUTFILE=${CMAKE_CURRENT_BINARY_DIR}/apps_pred/scene_0004.next.png)
occwm_apps_test(apps_predict_autoregressive ok "\"rollout_ms\""
  "predict|--model|${_apps_models}/small-hsta-only.occwm|--sequence|${_apps_seq}|--task|autoregressive|--out|apps_pred_ar|--json"
  -DOUTFILE=${CMAKE_CURRENT_BINARY_DIR}/apps_pred_ar/scene_0004.autoregressive.occseq)
# --load copy: the model read into memory gives the same run.
occwm_apps_test(apps_predict_load_copy ok "predict: median .* ms per forecast over 16"
  "predict|--model|${_m}|--sequence|${_apps_seq}|--load|copy|--render-frames|0|--out|apps_pred_copy")
occwm_apps_test(apps_predict_too_short fail "30 frames, the task needs 36"
  "predict|--model|${_m}|--sequence|${_apps_seq}|--task|autoregressive|--history|30|--out|apps_bad")
occwm_apps_test(apps_predict_not_a_model fail "scene_0004[.]occseq"
  "predict|--model|${_apps_seq}|--sequence|${_apps_seq}|--out|apps_bad")
# The model beside both baselines, with the baselines' JSON keys.
occwm_apps_test(apps_eval_model ok "\"miou\".*\"method\": \"pose-warp\".*\"task\": \"next\""
  "eval|--model|${_apps_models}/small-occworld.occwm|--baseline|pose-warp|--task|next|--data|${_apps_data}|--json")
occwm_apps_test(apps_eval_model_autoregressive ok "\"steps\""
  "eval|--model|${_apps_models}/small-ccsa-only.occwm|--task|autoregressive|--data|${_apps_data}|--json")
occwm_apps_test(apps_bench_runtime ok "\"rollout6_ms_p50\".*\"threads\": 2"
  "bench|--model|${_m}|--sequence|${_apps_seq}|--no-pytorch|--threads|1,2|--warmup|0|--reps|2|--load-reps|1|--json")
# Without --sequence: a synthetic scene generated in memory.
occwm_apps_test(apps_bench_generated_scene ok "\"rollout6_ms_p50\".*\"sequence\": \"generated in memory"
  "bench|--model|${_m}|--no-pytorch|--threads|1|--warmup|0|--reps|1|--load-reps|1|--json")
# Side by side with PyTorch on the same weights (the reference export of the fixture).
occwm_apps_test(apps_bench_pytorch ok "\"openblas_env_unset\": true.*\"ratio\""
  "bench|--model|${_m}|--reference|${_apps_models}/exports/small/roboocc|--sequence|${_apps_seq}|--threads|1|--warmup|0|--reps|1|--load-reps|1|--json|--source-dir|${PROJECT_SOURCE_DIR}|--no-onnxruntime")

# The C embedding example: a fixed-rate loop whose heap does not grow (it exits 1 if it does).
add_test(NAME apps_embed_c COMMAND occwm_embed ${_m} ${_apps_seq} 1000 1)
set_tests_properties(apps_embed_c PROPERTIES FIXTURES_REQUIRED "occwm_apps_data;occwm_test_models"
  LABELS cli PASS_REGULAR_EXPRESSION "worst .* ms per observe[+]predict.*heap in use before / after the loop")
add_test(NAME apps_embed_c_bad_model COMMAND occwm_embed ${_apps_seq} ${_apps_seq})
set_tests_properties(apps_embed_c_bad_model PROPERTIES FIXTURES_REQUIRED occwm_apps_data
  LABELS cli WILL_FAIL TRUE)

# The shipped roboocc-geo model (format 1.1, geometry head): predict (a rollout warps its own
# forecasts), eval, bench and the embedding example all run it.
set(_geo ${PROJECT_SOURCE_DIR}/models/roboocc-geo-small.occwm)
occwm_apps_test(apps_geo_predict_autoregressive ok "\"rollout_ms\""
  "predict|--model|${_geo}|--sequence|${_apps_seq}|--task|autoregressive|--out|apps_geo_ar|--json"
  -DOUTFILE=${CMAKE_CURRENT_BINARY_DIR}/apps_geo_ar/scene_0004.autoregressive.occseq)
occwm_apps_test(apps_geo_eval ok "\"miou\".*\"method\": \"pose-warp\".*\"task\": \"next\""
  "eval|--model|${_geo}|--baseline|pose-warp|--task|next|--data|${_apps_data}|--json")
occwm_apps_test(apps_geo_bench ok "\"rollout6_ms_p50\""
  "bench|--model|${_geo}|--sequence|${_apps_seq}|--no-pytorch|--threads|1|--warmup|0|--reps|2|--load-reps|1|--json")
add_test(NAME apps_embed_c_geo COMMAND occwm_embed ${_geo} ${_apps_seq} 1000 1)
set_tests_properties(apps_embed_c_geo PROPERTIES FIXTURES_REQUIRED occwm_apps_data
  LABELS cli PASS_REGULAR_EXPRESSION "worst .* ms per observe[+]predict.*heap in use before / after the loop")

# The default model, roboocc-aligned-small (format 1.4, no tokenizer, 13 classes on 12-class
# data): predict (a rollout fuses the observed frames), eval with its ablation, bench, and the
# embedding example with default session params (the model decides: its world model runs).
set(_aligned ${PROJECT_SOURCE_DIR}/models/roboocc-aligned-small.occwm)
occwm_apps_test(apps_aligned_predict_autoregressive ok "\"rollout_ms\""
  "predict|--model|${_aligned}|--sequence|${_apps_seq}|--task|autoregressive|--out|apps_aligned_ar|--json"
  -DOUTFILE=${CMAKE_CURRENT_BINARY_DIR}/apps_aligned_ar/scene_0004.autoregressive.occseq)
occwm_apps_test(apps_aligned_eval ok "\"method\": \"roboocc-aligned-small [(]ablation[)]\".*\"task\": \"next\""
  "eval|--model|${_aligned}|--ablation|--baseline|history-vote|--task|next|--data|${_apps_data}|--json")
occwm_apps_test(apps_aligned_bench ok "\"rollout6_ms_p50\""
  "bench|--model|${_aligned}|--sequence|${_apps_seq}|--no-pytorch|--threads|1|--warmup|0|--reps|2|--load-reps|1|--json")
add_test(NAME apps_embed_c_aligned COMMAND occwm_embed ${_aligned} ${_apps_seq} 1000 1)
set_tests_properties(apps_embed_c_aligned PROPERTIES FIXTURES_REQUIRED occwm_apps_data
  LABELS cli PASS_REGULAR_EXPRESSION "world model on.*worst .* ms per observe[+]predict.*heap in use before / after the loop")
set_tests_properties(apps_embed_c_geo PROPERTIES
  PASS_REGULAR_EXPRESSION "world model off.*worst .* ms per observe[+]predict.*heap in use before / after the loop")
# For tests in other directories (tests/install).
set(OCCWM_APPS_SEQ ${_apps_seq} PARENT_SCOPE)
