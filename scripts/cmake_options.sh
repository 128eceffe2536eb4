# Sourced by the scripts that configure a build (demo.sh, test.sh); not run on its own.
#
# A CMake cache keeps every -D value until it is named again, so a script that leaves an option
# out builds whatever the last configure of that folder chose (issue 22: demo.sh's
# VINSM_BUILD_TESTS=OFF stayed in build/ and test.sh's Release stage then ran no test).
# vinsm_configure therefore refuses to configure unless every option of the top-level
# CMakeLists.txt, and CMAKE_BUILD_TYPE, is named: a new option fails the scripts until each
# names it.

# The project's cache options: option(VINSM_...) and set(VINSM_... CACHE ...) lines of the
# top-level CMakeLists.txt, one per line.
vinsm_cmake_options() {
  sed -n -e 's/^[[:space:]]*option([[:space:]]*\(VINSM_[A-Z0-9_]*\).*/\1/p' \
    -e 's/^[[:space:]]*set([[:space:]]*\(VINSM_[A-Z0-9_]*\)[[:space:]].*CACHE.*/\1/p' \
    CMakeLists.txt
}

# vinsm_configure BUILD_DIR NAME=VALUE...: `cmake -S . -B BUILD_DIR -DNAME=VALUE...`, after
# checking that CMAKE_BUILD_TYPE and every project option are among the NAMEs.
vinsm_configure() {
  local dir=$1 kv name missing=()
  shift
  local named=" "
  for kv in "$@"; do named+="${kv%%=*} "; done
  for name in CMAKE_BUILD_TYPE $(vinsm_cmake_options); do
    [[ $named == *" $name "* ]] || missing+=("$name")
  done
  if ((${#missing[@]})); then
    echo "vinsm_configure $dir: name ${missing[*]} (a cached value would decide otherwise;" \
      "scripts/cmake_options.sh)" >&2
    return 2
  fi
  local args=()
  for kv in "$@"; do args+=("-D$kv"); done
  cmake -S . -B "$dir" "${args[@]}"
}
