# The node against a real roscore (started and stopped by the test itself, loopback only,
# bounded in time): replay equals `occwm predict`, faults counted, snapshot resume.
add_test(NAME ros_node
  COMMAND ${OCCWM_PYTHON3} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_ros_node.py
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(ros_node PROPERTIES
  LABELS "ros;python"
  TIMEOUT 600
  COST 60
  ENVIRONMENT "PYTHONPATH=${CMAKE_SOURCE_DIR}/tools/python:${CMAKE_CURRENT_BINARY_DIR}/../generated/python;OCCWM_BIN=$<TARGET_FILE:occwm>;OCCWM_ROS_NODE=$<TARGET_FILE:occwm_ros>;OCCWM_SOURCE_DIR=${CMAKE_SOURCE_DIR};OMP_NUM_THREADS=1")
