# Build, test, run every scene, render thumbnails, compare each recording with the last successful run's on the
# same branch (or the pull request's base), write the report, put its table in the job summary, and upload
# the report folder (recordings, summaries, thumbnails, index.html, the web viewer) as one artifact.
name: recordings

on:
  push:
  pull_request:
  workflow_dispatch:

permissions:
  contents: read
  actions: read # to download the previous run's artifact (the baseline)

jobs:
  recordings:
    runs-on: ubuntu-latest
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v4

      - uses: dtolnay/rust-toolchain@stable

      - uses: Swatinem/rust-cache@v2

      - name: Install the Rerun viewer and a software Vulkan driver (Chrome is on the runner)
        run: |
          sudo apt-get update && sudo apt-get install -y mesa-vulkan-drivers
          pip install rerun-sdk==0.36.3
          rerun analytics disable

      - name: Build and test (the README's test command, with the tests that need Chrome and the viewer)
        run: cargo test --release -- --include-ignored

      - name: Run every scene
        # Exits non-zero if any scene is invalid, fails or diverges; the thumbnails (the viewer is installed
        # above) and the report are still written.
        run: cargo run --release -- run --all scenes --out-dir artifacts

      - name: Read every recording back
        if: always()
        run: cargo run --release -- verify artifacts/*.rrd

      - name: Fetch the baseline (the last successful run's report on this branch, or on the PR's base)
        if: always()
        env:
          GH_TOKEN: ${{ github.token }}
        run: |
          branch="${GITHUB_BASE_REF:-$GITHUB_REF_NAME}"
          id=$(gh run list --repo "$GITHUB_REPOSITORY" --workflow recordings.yml --branch "$branch" \
                 --status success --limit 1 --json databaseId --jq '.[0].databaseId // empty')
          if [ -n "$id" ]; then
            gh run download "$id" --repo "$GITHUB_REPOSITORY" --name drape-report --dir baseline \
              || echo "run $id has no drape-report artifact (expired?): no baseline"
          else
            echo "no earlier successful run on $branch: no baseline"
          fi

      - name: Compare with the baseline (the report marks changed motion)
        if: always()
        run: |
          [ -d baseline ] || exit 0
          for rrd in artifacts/*.rrd; do
            name=$(basename "$rrd" .rrd)
            [ -f "baseline/$name.rrd" ] || continue
            cargo run --release --quiet -- diff "baseline/$name.rrd" "$rrd" --summary "artifacts/$name.diff.json" || true
          done

      - name: Write the report and the job summary
        if: always()
        run: |
          cargo run --release -- report artifacts
          cat artifacts/summary.md >> "$GITHUB_STEP_SUMMARY"

      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: drape-report
          path: artifacts/
