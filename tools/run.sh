#!/usr/bin/env bash
# rhp's one entry point:
#   tools/run.sh build   install what is missing, configure and build (Release); binaries in build/bin/
#   tools/run.sh test    build, run the whole ctest suite, then the sanitizer builds' suites
#   tools/run.sh demo    build and run the demo job on its embedded defaults
# Environment: RHP_JOBS (parallel build jobs, default: number of cores),
#              RHP_SANITIZERS=0 skips the ASan/UBSan and TSan passes of `test` (for quick local loops).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
jobs=${RHP_JOBS:-$(nproc)}

configure_and_build() {  # <build dir> [extra cmake args...] [-- <targets...>]
  local dir=$1
  shift
  local cmake_args=() targets=()
  while (($#)) && [[ $1 != -- ]]; do
    cmake_args+=("$1")
    shift
  done
  if (($#)); then
    shift
    targets=("$@")
  fi
  if [[ ! -f "$dir/build.ninja" ]]; then
    cmake -S . -B "$dir" -G Ninja "${cmake_args[@]}"
  else
    cmake -S . -B "$dir" "${cmake_args[@]}" >/dev/null
  fi
  if ((${#targets[@]})); then
    cmake --build "$dir" --parallel "$jobs" --target "${targets[@]}"
  else
    cmake --build "$dir" --parallel "$jobs"
  fi
}

build_release() {
  "$root/tools/install_deps.sh"
  configure_and_build build -DCMAKE_BUILD_TYPE=Release
}

run_tests() {
  build_release
  echo "== ctest: Release"
  ctest --test-dir build --no-tests=error --output-on-failure --parallel "$jobs" --timeout 600
  if [[ "${RHP_SANITIZERS:-1}" != "0" ]]; then
    # Every unit, integration and threads test, DDS Security, and of the end-to-end scripts the
    # demo (rhpd, the virtual cell, camera perception, recording: the daemon's whole path once).
    # The other end-to-end scripts run serially for minutes each; they ran in the Release pass,
    # and their code paths run here through the unit and integration tests. The VM-hosted tests
    # need the VM's kernel, not a sanitizer; the lint checks the sources, as the Release pass did.
    echo "== ctest: ASan+UBSan (unit, integration, threads; DDS Security and the demo end to end)"
    configure_and_build build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRHP_SANITIZE=address,undefined -- sanitizer_tests
    export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    ctest --test-dir build-asan --no-tests=error --output-on-failure --parallel "$jobs" --timeout 900 -LE "vcan|lint|e2e"
    ctest --test-dir build-asan --no-tests=error --output-on-failure --timeout 900 -R '^demo_end_to_end$|^DdsSecurity\.'
    unset ASAN_OPTIONS UBSAN_OPTIONS
    echo "== ctest: TSan (threaded tests)"
    configure_and_build build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRHP_SANITIZE=thread -- threads_tests
    TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$root/tools/tsan.supp" OMP_NUM_THREADS=1 \
      ctest --test-dir build-tsan --no-tests=error --output-on-failure --parallel "$jobs" --timeout 900 -L threads
  fi
}

run_demo() {
  build_release
  mkdir -p out/demo
  ./build/bin/rhp demo --out out/demo
}

case "${1:-}" in
  build) build_release ;;
  test) run_tests ;;
  demo) run_demo ;;
  *)
    echo "usage: tools/run.sh build|test|demo" >&2
    exit 2
    ;;
esac
