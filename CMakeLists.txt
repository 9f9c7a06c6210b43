# The compiled parts of ppm_pin, built by scikit-build-core when the package is installed
# (pip install . / pip wheel .): nothing is compiled at run time.
#
#   ppm_pin.models._chain  the closed-chain dynamics (cpp/chain) on Pinocchio's C++ API, bound with
#                       boost.python (it takes pinocchio.Model objects, as Pinocchio's own extension
#                       libraries do) and the numpy C API; linked against the libpinocchio_default
#                       and libboost_python of the pin wheel it was built with (pinned exactly in
#                       pyproject.toml: the cmeel libraries carry no version in their names).
#   ppm_pin.paper.symbolic.closed_form_<kind>  the closed forms of eqs. (8)-(14), printed and derived (C).
cmake_minimum_required(VERSION 3.18...3.31)
project(ppm_pin LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# -O2 and no -march=native: wheels move between machines
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG")

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# The pin wheel's CMake prefix (cmeel.prefix in the build environment's site-packages, as `python -m
# cmeel cmake` prints it): Pinocchio, Boost, Eigen (cmeel-eigen), urdfdom (cmeel-urdfdom-headers).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(PREPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(pinocchio CONFIG REQUIRED)

# (pinocchioConfig's FindBoost call leaves Boost_USE_DEBUG_RUNTIME set, which rejects the wheel's
# release-runtime libboost_python in the config-mode search below)
set(Boost_USE_DEBUG_RUNTIME OFF)
set(Boost_PYTHON_VERSION "${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}")
find_package(Boost CONFIG REQUIRED COMPONENTS python)

# The closed-chain core: one translation unit per job, compiled in parallel.
add_library(ppm_chain OBJECT
  cpp/chain/model.cpp
  cpp/chain/closures.cpp
  cpp/chain/assembly.cpp
  cpp/chain/dynamics.cpp
  cpp/chain/derivatives.cpp
  cpp/control/pid_law.cpp)
target_link_libraries(ppm_chain PUBLIC pinocchio::pinocchio_default)
target_compile_options(ppm_chain PRIVATE -Wall -Wno-deprecated-declarations -fno-semantic-interposition)
# Hidden symbols: calls between the core's functions stay inside the module and may be inlined
# (with default visibility and -fPIC every call could be interposed, and none is inlined).
set_target_properties(ppm_chain PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                           VISIBILITY_INLINES_HIDDEN ON)

Python_add_library(_chain MODULE WITH_SOABI cpp/bindings/chain_module.cpp)
target_link_libraries(_chain PRIVATE ppm_chain Boost::python Python::NumPy)
target_compile_options(_chain PRIVATE -Wall -Wno-deprecated-declarations -ffp-contract=off)
# The law of eq. (18) (and the closed loop's encoder in the bindings): no fused multiply-adds, the
# rounding of numpy's elementwise arithmetic on every machine.
set_source_files_properties(cpp/control/pid_law.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_target_properties(_chain PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
# ppm_pin/models/_chain*.so finds libpinocchio_default and libboost_python in the cmeel prefix of the same
# site-packages (and `import pinocchio`, which the module does first, has loaded them already).
set_target_properties(_chain PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
install(TARGETS _chain LIBRARY DESTINATION ppm_pin/models)

# The compiled closed forms of ppm_pin.paper.symbolic: generated C committed in cpp/closed_form (written by
# `python -m ppm_pin.paper.symbolic.compiled`; tests/test_compiled_closed_forms.py fails when stale), one
# CPython extension module per model kind. No fused multiply-adds: the same rounding on every machine.
foreach(kind paper derived)
  Python_add_library(closed_form_${kind} MODULE WITH_SOABI cpp/closed_form/closed_form_${kind}.c)
  target_link_libraries(closed_form_${kind} PRIVATE Python::NumPy)
  target_compile_options(closed_form_${kind} PRIVATE -ffp-contract=off -fno-math-errno)
  set_target_properties(closed_form_${kind} PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF C_VISIBILITY_PRESET hidden)
  install(TARGETS closed_form_${kind} LIBRARY DESTINATION ppm_pin/paper/symbolic)
endforeach()
