cmake_minimum_required(VERSION 3.21)
project(gaze_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  msg/ArmEvent.msg
  msg/ArmStatus.msg
  msg/Belief.msg
  msg/Beliefs.msg
  msg/DecisionPoint.msg
  msg/Detection.msg
  msg/Detections.msg
  msg/DiscoveryMap.msg
  msg/GazeDecision.msg
  msg/GazeState.msg
  msg/GroundTruth.msg
  msg/HandState.msg
  msg/OculomotorState.msg
  msg/OptionOutcome.msg
  msg/Score.msg
  msg/TrialConditions.msg
  msg/WorldGeometry.msg
)
set(srv_files
  srv/ExecuteOption.srv
  srv/Fixate.srv
  srv/QueryBeliefs.srv
  srv/RemoveEntity.srv
  srv/ResetTrial.srv
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

# The PyPI ROS wheels export include directories of the machine they were built
# on (/opt/python/cp311-cp311/...). Replace them with this machine's Python and
# NumPy headers, or CMake refuses the imported targets.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^/opt/python/")
        set(_changed TRUE)
        if(_dir MATCHES "numpy")
          list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
        else()
          list(APPEND _fixed ${Python3_INCLUDE_DIRS})
        endif()
      else()
        list(APPEND _fixed ${_dir})
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
