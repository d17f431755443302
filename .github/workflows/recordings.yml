# Build, test, run every scene, render thumbnails, and upload recordings, summaries and thumbnails.
name: recordings

on:
  push:
  pull_request:
  workflow_dispatch:

jobs:
  recordings:
    runs-on: ubuntu-latest
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v4

      - uses: dtolnay/rust-toolchain@stable

      - uses: Swatinem/rust-cache@v2

      - name: Build and test (the README's test command)
        run: cargo test --release

      - name: Run every scene
        # Exits non-zero if any scene is invalid, fails or diverges; the table lists each one.
        run: cargo run --release -- run --all scenes --out-dir artifacts

      - name: Read every recording back
        run: cargo run --release -- verify artifacts/*.rrd

      - name: Install the Rerun viewer and a software Vulkan driver
        run: |
          sudo apt-get update && sudo apt-get install -y mesa-vulkan-drivers
          pip install rerun-sdk==0.36.3
          rerun analytics disable

      - name: Render thumbnails of the last frame
        run: cargo run --release -- thumbnail artifacts/*.rrd --out-dir artifacts

      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: drape-recordings
          path: |
            artifacts/*.rrd
            artifacts/*.summary.json
            artifacts/*.png
