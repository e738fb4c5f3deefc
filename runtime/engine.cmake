# The inference engine (issue 5): kernels, Model/Session, C API. Included by runtime/CMakeLists.txt.
target_sources(occwm_runtime_objects PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/activation.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/conv.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_avx2.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_avx512.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_avx512_bf16.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_bf16_portable.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_int8.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_avx512_vnni.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_portable.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/geo.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/aligned_avx512.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/geo_history.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/isa.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/label_conv.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/ops.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/ops_avx512.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/parallel.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/thread_pool.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/log.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/model.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/model_load.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/plan.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/pose.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/prepare.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/session.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/session_state.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/session_committed.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/status.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/tokenizer_exec.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/world_exec.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine/geo_exec.cpp)

# exp/SiLU (kernels/fast_math.h) vectorise only when the compiler may if-convert float code;
# the runtime never enables floating-point traps.
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/src/kernels/ops.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/activation.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/geo.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
# The AVX-512 classifier sums its logits in the portable loop's order (separate multiply and add)
# so that its labels equal the portable kernel's: no contraction into FMAs there.
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/src/kernels/ops_avx512.cpp
  PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-ffp-contract=off")
# The aligned history warp: the AVX-512 lanes and the portable loop compute each voxel's vote in
# the reference's double arithmetic (aligned_detail.h), equal bit for bit on any build.
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/src/kernels/aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/aligned_avx512.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# The int8 GEMM: the VNNI kernel's fp32 epilogue and the portable loop's, the same separate
# multiplies and adds (equal bit for bit).
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_int8.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/gemm_avx512_vnni.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# The reference twins of the kernels (kernels/reference.h, kernels/geo_reference.h): the plain
# loops every optimised kernel is tested against. Tests and benchmarks link them; the shipped
# library (static and shared) does not carry them.
add_library(occwm_kernel_reference STATIC
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/reference.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kernels/geo_reference.cpp)
target_include_directories(occwm_kernel_reference PUBLIC ${CMAKE_CURRENT_LIST_DIR}/src)
target_link_libraries(occwm_kernel_reference PUBLIC occwm_runtime PRIVATE occwm_project_options)
