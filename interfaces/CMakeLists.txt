cmake_minimum_required(VERSION 3.21)
project(aiosugar_interfaces)

# --- Locate the prefix where the pip-installed ROS wheels put share/ lib/ include/
# (sys.prefix of a venv, or pip's isolated build-env overlay). Derive it from a
# pure-python ROS wheel module: <prefix>/lib/pythonX.Y/site-packages/rosidl_adapter
if(NOT ROS_WHEELS_PREFIX)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c
      "import pathlib, rosidl_adapter; print(pathlib.Path(rosidl_adapter.__file__).resolve().parents[4])"
    OUTPUT_VARIABLE ROS_WHEELS_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
    COMMAND_ERROR_IS_FATAL ANY)
endif()
message(STATUS "ROS wheels prefix: ${ROS_WHEELS_PREFIX}")
list(PREPEND CMAKE_PREFIX_PATH "${ROS_WHEELS_PREFIX}")
# ament_index_get_resources() reads $ENV{AMENT_PREFIX_PATH} at configure time
set(ENV{AMENT_PREFIX_PATH} "${ROS_WHEELS_PREFIX}")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(service_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ComponentStatus.msg"
  "msg/ActionTrace.msg"
  "msg/RunTrace.msg"
  "srv/ExecuteMethod.srv"
  "srv/Describe.srv"
  DEPENDENCIES builtin_interfaces service_msgs
)

# Workaround: exported *__rosidl_generator_py targets of the PyPI wheels point
# at /opt/python/cp311-cp311/... (the manylinux build image). Re-point them.
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_t IN LISTS _imported)
  if(_t MATCHES "__rosidl_generator_py$")
    set_target_properties(${_t} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
