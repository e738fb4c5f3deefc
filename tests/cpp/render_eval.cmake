# Tests of the render / eval tools (occwm_render, occwm_eval and the stats/render/eval commands).
occwm_gtest(test_render test_render.cpp)
target_link_libraries(test_render PRIVATE occwm::render PNG::PNG)

# Sequence files for the CLI tests, written once per ctest run (fixture occwm_cli_data).
add_executable(test_eval_fixture_main test_eval_fixture_main.cpp)
target_link_libraries(test_eval_fixture_main PRIVATE occwm_project_options occwm::runtime)
set(OCCWM_CLI_DATA ${CMAKE_CURRENT_BINARY_DIR}/cli_data)
add_test(NAME cli_make_data COMMAND test_eval_fixture_main ${OCCWM_CLI_DATA})
set_tests_properties(cli_make_data PROPERTIES FIXTURES_SETUP occwm_cli_data LABELS cli)

occwm_gtest(test_baselines test_baselines.cpp)
target_link_libraries(test_baselines PRIVATE occwm::eval)

occwm_gtest(test_eval test_eval.cpp)
target_link_libraries(test_eval PRIVATE occwm::eval)
target_compile_definitions(test_eval
  PRIVATE OCCWM_GEO_MODEL="${PROJECT_SOURCE_DIR}/models/roboocc-geo-small.occwm")

occwm_gtest(test_stats test_stats.cpp)
target_link_libraries(test_stats PRIVATE occwm::eval)

# CLI tests: run the occwm binary (tests/cli/run_cli.cmake checks exit code and messages).
set(_run_cli ${PROJECT_SOURCE_DIR}/tests/cli/run_cli.cmake)
function(occwm_cli_test name expect regex args)
  add_test(NAME ${name}
    COMMAND ${CMAKE_COMMAND} -DOCCWM=$<TARGET_FILE:occwm> "-DARGS=${args}" -DEXPECT=${expect}
      "-DREGEX=${regex}" ${ARGN} -P ${_run_cli}
    WORKING_DIRECTORY ${OCCWM_CLI_DATA})
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED occwm_cli_data LABELS cli)
endfunction()

# Damaged files: every command fails with a message naming the file and the problem.
set(_trunc "truncated[.]occseq: corrupt or truncated")
set(_wrongid "wrongid[.]occseq: not an occwm sequence file")
foreach(cmd stats render eval)
  if(cmd STREQUAL "stats")
    set(_t "stats|truncated.occseq")
    set(_w "stats|wrongid.occseq")
  elseif(cmd STREQUAL "render")
    set(_t "render|--sequence|truncated.occseq|--out|t.png")
    set(_w "render|--sequence|wrongid.occseq|--out|w.png")
  else()
    set(_t "eval|--baseline|copy-last|--task|next|--data|truncated.occseq")
    set(_w "eval|--baseline|pose-warp|--task|autoregressive|--data|wrongid.occseq")
  endif()
  occwm_cli_test(cli_${cmd}_truncated fail "${_trunc}" "${_t}")
  occwm_cli_test(cli_${cmd}_wrong_identifier fail "${_wrongid}" "${_w}")
endforeach()
occwm_cli_test(cli_eval_pred_truncated fail "${_trunc}" "eval|--pred|truncated.occseq|--data|room.occseq")
occwm_cli_test(cli_eval_gt_truncated fail "${_trunc}" "eval|--pred|room.occseq|--data|truncated.occseq")
occwm_cli_test(cli_stats_missing fail "nothing-here: no such file" "stats|nothing-here")
occwm_cli_test(cli_eval_too_short fail "short[.]occseq: has 8 frames.*needs at least 17"
  "eval|--baseline|copy-last|--task|next|--data|short.occseq")
occwm_cli_test(cli_eval_view_needs_masks fail "nomask[.]occseq: frame 1 .*no in-view mask"
  "eval|--baseline|copy-last|--task|next|--region|view|--data|nomask.occseq")
occwm_cli_test(cli_eval_missing_split fail "no split directory \"test\""
  "eval|--baseline|copy-last|--task|next|--data|data|--split|test|--json")
occwm_cli_test(cli_render_bad_frame fail "room[.]occseq: frame 25 requested"
  "render|--sequence|room.occseq|--frame|25|--out|bad.png")

# Working commands.
occwm_cli_test(cli_render_ok ok "" "render|--sequence|room.occseq|--frames|0,10,19|--frustum|--out|room.png"
  -DOUTFILE=${OCCWM_CLI_DATA}/room.png)
occwm_cli_test(cli_stats_json ok "\"frames\": 55.*\"splits\": {.*\"train\": {.*\"frames\": 17.*\"val\": {.*\"frames\": 38"
  "stats|data|--json")
occwm_cli_test(cli_stats_markdown ok "[|] total [|] Occ-ScanNet [(]real[)] [|]" "stats|data")
occwm_cli_test(cli_eval_next_json ok "\"frames_evaluated\": 32.*\"method\": \"pose-warp\".*\"task\": \"next\""
  "eval|--baseline|pose-warp|--task|next|--data|data|--json")
occwm_cli_test(cli_eval_ar_markdown ok "Step 6 mIoU [|] Avg IoU [|] Avg mIoU"
  "eval|--baseline|copy-last|--task|autoregressive|--data|data|--region|view")
occwm_cli_test(cli_eval_pred_self ok "\"iou\": 100[.]0,.*\"miou\": 100[.]0,.*\"task\": \"files\""
  "eval|--pred|data/val|--data|data|--json")
# Sliding windows (--sliding [--stride S]): data/val holds 20 + 18 frames.
occwm_cli_test(cli_eval_sliding_json ok
  "\"frames_evaluated\": 96,.*\"scenes\": 2,.*\"sliding\": true,.*\"window_stride\": 1,.*\"windows\": 6"
  "eval|--baseline|pose-warp|--task|next|--sliding|--stride|1|--data|data|--json")
occwm_cli_test(cli_eval_sliding_markdown ok "6 windows [(]stride 3[)] of 2 scenes, 36 frames scored"
  "eval|--baseline|copy-last|--task|autoregressive|--sliding|--stride|3|--data|data")
occwm_cli_test(cli_eval_stride_needs_sliding fail "--stride needs --sliding"
  "eval|--baseline|copy-last|--task|next|--stride|3|--data|data")
occwm_cli_test(cli_eval_stride_negative fail "--stride must be >= 0"
  "eval|--baseline|copy-last|--task|next|--sliding|--stride|-1|--data|data")
occwm_cli_test(cli_eval_sliding_not_with_pred fail "--sliding/--stride apply to .*not to --pred"
  "eval|--pred|data/val|--data|data|--sliding")
occwm_cli_test(cli_eval_sliding_too_short fail "short[.]occseq: has 8 frames.*needs at least 17"
  "eval|--baseline|copy-last|--task|next|--sliding|--data|short.occseq")
occwm_cli_test(cli_stats_one_file ok "\"frames\": 20,.*\"in_view\": {" "stats|room.occseq|--json")
occwm_cli_test(cli_render_missing_file fail "no-such[.]occseq: cannot open"
  "render|--sequence|no-such.occseq|--out|x.png")

# Observers, tracks and regions (issue 23).
occwm_cli_test(cli_eval_pred_unseen fail "region unseen needs the protocol"
  "eval|--pred|room.occseq|--data|room.occseq|--region|unseen")
occwm_cli_test(cli_eval_pred_dynamic fail "region dynamic needs the protocol"
  "eval|--pred|room.occseq|--data|room.occseq|--region|dynamic")
occwm_cli_test(cli_synth_bad_track fail "track \"mini-lidar\" is not <split>"
  "synth|--track|mini-lidar|--out|bad-track")
