# A scene folder too big for one machine: a matrix of N shards, each running its share of the sorted scenes
# (`drape run --all DIR --shard K/N`), then one job that gathers the shards' folders into one report.
# Start it from the Actions tab (workflow_dispatch) with the folder of scenes; change SHARDS and the matrix
# together.
name: sweep

on:
  workflow_dispatch:
    inputs:
      scenes:
        description: "folder of scene files (*.toml) to run"
        default: scenes
        required: true

permissions:
  contents: read

env:
  SHARDS: 4

jobs:
  shard:
    runs-on: ubuntu-latest
    timeout-minutes: 90
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - run: cargo build --release

      - name: Run shard ${{ matrix.shard }} of ${{ env.SHARDS }}
        # Non-zero when one of its scenes is invalid, fails or diverges; its summaries are written either way.
        run: target/release/drape run --all "${{ inputs.scenes }}" --out-dir out --shard ${{ matrix.shard }}/$SHARDS

      - name: Thumbnails
        if: always()
        run: |
          sudo apt-get update && sudo apt-get install -y mesa-vulkan-drivers
          pip install rerun-sdk==0.36.3 && rerun analytics disable
          ls out/*.rrd >/dev/null 2>&1 || exit 0
          target/release/drape thumbnail out/*.rrd --out-dir out

      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: shard-${{ matrix.shard }}
          path: out/

  gather:
    needs: shard
    if: always()
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - run: cargo build --release

      - uses: actions/download-artifact@v4
        with:
          pattern: shard-*
          path: sweep # one subfolder per shard: sweep/shard-1/, sweep/shard-2/, ...

      - name: One report over every shard
        run: |
          pip install rerun-sdk==0.36.3 && rerun analytics disable   # to copy the web viewer into sweep/viewer/
          target/release/drape report sweep
          cat sweep/summary.md >> "$GITHUB_STEP_SUMMARY"

      - uses: actions/upload-artifact@v4
        with:
          name: sweep-report
          path: sweep/
