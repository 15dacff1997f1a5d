# ctest suite of strongarm_rt.  Every test is a program that exits non-zero on failure.
function(sa_test name)
  add_executable(${name} ${name}.c)
  target_compile_options(${name} PRIVATE ${SA_WARN})
  target_link_libraries(${name} PRIVATE strongarm_plant)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 60)
endfunction()

sa_test(test_filter)
sa_test(test_errors)
sa_test(test_config)
sa_test(test_controller)
sa_test(test_fault_suite)
# the hot path must not allocate: malloc & co. are wrapped and counted
target_link_options(test_controller PRIVATE -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc -Wl,--wrap=free)

# the core uses no OS call and no heap: its undefined symbols are an allow-list
# (not in a sanitizer build, whose instrumentation adds runtime symbols)
if(NOT SA_SANITIZE)
add_test(NAME core_symbols COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:strongarm_rt>
         -P ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.cmake)
endif()

# the fault table program runs and prints every row as PASS
add_test(NAME fault_table COMMAND sa_fault_table)
set_tests_properties(fault_table PROPERTIES PASS_REGULAR_EXPRESSION "11 of 11 rows pass" FAIL_REGULAR_EXPRESSION "FAIL")

if(SA_BUILD_POSIX)
  # the harness's timing statistics: one quantile definition, never above the maximum
  add_executable(test_loop_stats test_loop_stats.c)
  target_compile_options(test_loop_stats PRIVATE ${SA_WARN})
  target_link_libraries(test_loop_stats PRIVATE strongarm_posix)
  add_test(NAME test_loop_stats COMMAND test_loop_stats)
  set_tests_properties(test_loop_stats PROPERTIES TIMEOUT 60)
  # HIL smoke test: two processes, 2 s at 1 kHz, CSV log checked afterwards.
  # Lenient timing tolerances: CI shares 2 cores with the other tests.
  add_test(NAME hil_smoke COMMAND ${CMAKE_COMMAND} -DHIL=$<TARGET_FILE:sa_hil>
           -DCSV=${CMAKE_CURRENT_BINARY_DIR}/hil_smoke.csv -P ${CMAKE_CURRENT_SOURCE_DIR}/check_hil.cmake)
  set_tests_properties(hil_smoke PROPERTIES TIMEOUT 60 RUN_SERIAL TRUE)
  # exit status 1 when the replayed outputs differ from the closed loop's
  add_test(NAME bench_smoke COMMAND sa_bench --steps 20000 --hil-seconds 0)
  set_tests_properties(bench_smoke PROPERTIES TIMEOUT 60 FAIL_REGULAR_EXPRESSION "identical to method A: NO")
endif()

find_program(VALGRIND valgrind)
if(VALGRIND AND NOT SA_SANITIZE)
  add_test(NAME valgrind_controller COMMAND ${VALGRIND} --error-exitcode=9 --leak-check=full -q $<TARGET_FILE:test_controller>)
  add_test(NAME valgrind_filter COMMAND ${VALGRIND} --error-exitcode=9 --leak-check=full -q $<TARGET_FILE:test_filter>)
  set_tests_properties(valgrind_controller valgrind_filter PROPERTIES TIMEOUT 120)
endif()

find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND AND NOT SA_SANITIZE)
  # ctypes mirror of the public structs: sizes, offsets and a few calls
  add_test(NAME ctypes_layout COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_ctypes.py
           $<TARGET_FILE:strongarm_rt_shared>)
endif()
