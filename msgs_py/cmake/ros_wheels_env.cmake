# Injected right after project() through -DCMAKE_PROJECT_INCLUDE (see ../pyproject.toml).
#
# Makes a rosidl interface package buildable against the ROS 2 Jazzy wheels that live
# in the Python environment doing the build (a venv), instead of a sourced /opt/ros:
#
#  1. The ROS wheels install their CMake configs, libraries and ament index under the
#     environment root (sys.prefix: share/, lib/). Put that root on CMAKE_PREFIX_PATH and
#     AMENT_PREFIX_PATH so find_package(ament_cmake / rosidl_default_generators / std_msgs
#     ...) and the rosidl generators find them.
#  2. The wheels' exported <pkg>__rosidl_generator_py targets carry the include dirs of
#     the manylinux machine they were built on (/opt/python/cp311-cp311/...), which makes
#     CMake stop at generate time with "includes non-existent path". Once the whole
#     project is configured (deferred call), rewrite those stale entries to this
#     interpreter's Python and NumPy include dirs.
#  3. Installed binaries get an RPATH so they resolve their sibling ROS libraries without
#     LD_LIBRARY_PATH: lib/*.so -> $ORIGIN, lib/pythonX.Y/site-packages/<pkg>/*.so ->
#     $ORIGIN/../../.. (= lib/).

if(NOT Python3_EXECUTABLE)
  if(Python_EXECUTABLE)
    set(Python3_EXECUTABLE "${Python_EXECUTABLE}")
  else()
    message(FATAL_ERROR "ros_wheels_env.cmake: Python3_EXECUTABLE is not set (scikit-build-core sets it)")
  endif()
endif()

execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import sys; print(sys.prefix, end='')"
  OUTPUT_VARIABLE ROS_WHEELS_PREFIX
  RESULT_VARIABLE _ros_wheels_rc)
if(NOT _ros_wheels_rc EQUAL 0 OR NOT EXISTS "${ROS_WHEELS_PREFIX}/share/ament_index")
  message(FATAL_ERROR
    "ros_wheels_env.cmake: no ROS wheels found under '${ROS_WHEELS_PREFIX}' "
    "(expected share/ament_index; install the ros-jazzy-* build wheels first)")
endif()
message(STATUS "ROS wheels prefix: ${ROS_WHEELS_PREFIX}")

list(PREPEND CMAKE_PREFIX_PATH "${ROS_WHEELS_PREFIX}")
if(DEFINED ENV{AMENT_PREFIX_PATH} AND NOT "$ENV{AMENT_PREFIX_PATH}" STREQUAL "")
  set(ENV{AMENT_PREFIX_PATH} "${ROS_WHEELS_PREFIX}:$ENV{AMENT_PREFIX_PATH}")
else()
  set(ENV{AMENT_PREFIX_PATH} "${ROS_WHEELS_PREFIX}")
endif()

set(CMAKE_INSTALL_RPATH "\$ORIGIN;\$ORIGIN/../../..")

function(_ros_wheels_fix_python_include_dirs)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c
      "import sysconfig, numpy; print(sysconfig.get_paths()['include'] + ';' + numpy.get_include(), end='')"
    OUTPUT_VARIABLE _local_inc
    RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "ros_wheels_env.cmake: cannot query Python/NumPy include dirs")
  endif()
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  set(_fixed "")
  foreach(_t IN LISTS _targets)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _inc)
      continue()
    endif()
    set(_new "")
    set(_changed FALSE)
    foreach(_d IN LISTS _inc)
      if(NOT _d MATCHES "^\\$<" AND NOT EXISTS "${_d}"
         AND (_d MATCHES "/include/python3" OR _d MATCHES "/numpy/"))
        set(_changed TRUE)
      else()
        list(APPEND _new "${_d}")
      endif()
    endforeach()
    if(_changed)
      list(APPEND _new ${_local_inc})
      list(REMOVE_DUPLICATES _new)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_new}")
      list(APPEND _fixed ${_t})
    endif()
  endforeach()
  list(LENGTH _fixed _n)
  message(STATUS "ros_wheels_env.cmake: rewrote Python/NumPy include dirs of ${_n} imported targets")
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _ros_wheels_fix_python_include_dirs)
