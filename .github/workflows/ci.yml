# For those who host refshade on GitHub: the crate built and tested on the three systems users
# run it on. The full suite (`.ci/run`: Chromium, lavapipe, Blender, Slurm, glTF-Validator,
# the Python package) is the Linux job; macOS and Windows build the binary, render the default
# scene and run the tests that need nothing but the crate (the closed forms, the scene files,
# ray casting and rasterizing, the properties, the extremes). Those runners have no Vulkan
# adapter, so the GPU path is not exercised there.
name: ci
on: [push, pull_request]
jobs:
  linux:
    runs-on: ubuntu-latest
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - run: CI=true bash .ci/run
  others:
    strategy:
      fail-fast: false
      matrix:
        os: [macos-latest, windows-latest, ubuntu-24.04-arm]
    runs-on: ${{ matrix.os }}
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - run: cargo build --release
      - run: cargo run --release -- render -o default.png
      - run: cargo test --release --lib
      - shell: bash
        # CI unset: the tests that need Chromium, Blender or a GPU skip instead of failing
        run: env -u CI cargo test --release --test tests -- closed_form scene_file scene_format_doc raycast:: raster:: properties extremes normals
