# Nightly verification: the paper beam and its refinements on every engine, in shards, merged
# into one agreement report (report.md, report.html, report.junit.xml, report.json) kept as an
# artifact, and compared with the last good night's report (diff.md: what moved, and which
# provenance moved with it).
#
# A shard's FAIL fails its job, after its report is uploaded. The merge runs whatever the shards
# did, fails on a FAIL row or on drift against the baseline, and saves its report as the new
# baseline only when it passed without drift (or when a manual run accepts the drift).
name: nightly-crosscheck
on:
  schedule:
    - cron: "17 2 * * *"
  workflow_dispatch:
    inputs:
      accept_drift:
        description: "Save this run's report as the baseline even if answers drifted (it must still PASS)"
        type: boolean
        default: false

defaults:
  run:
    shell: bash

jobs:
  shard:
    runs-on: ubuntu-latest
    container: debian:12
    timeout-minutes: 350
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3]
    steps:
      # git before the checkout, so that it is a git checkout (build.rs bakes its commit into
      # the report's provenance).
      - name: git
        run: apt-get update -q && apt-get install -y -q git ca-certificates
      - uses: actions/checkout@v4
      - name: Engines and toolchain
        run: |
          git config --global --add safe.directory "$GITHUB_WORKSPACE"
          bash .ci/install-engines
          DEBIAN_FRONTEND=noninteractive apt-get install -y -q curl build-essential
          curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
      - name: Cross-check shard ${{ matrix.shard }}/3
        id: run
        run: |
          . "$HOME/.cargo/env"
          set +e
          cargo run --release -- crosscheck compare/nightly.toml --shard ${{ matrix.shard }}/3 --out shard${{ matrix.shard }}
          status=$?
          echo "status=$status" >> "$GITHUB_OUTPUT"
          if [ -f shard${{ matrix.shard }}/report.md ]; then
            sed -n '1,/^Relative differences/p' shard${{ matrix.shard }}/report.md >> "$GITHUB_STEP_SUMMARY"
          fi
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: shard${{ matrix.shard }}
          path: shard${{ matrix.shard }}
          if-no-files-found: warn
      - name: Fail on a FAIL row
        if: steps.run.outputs.status != '0'
        run: |
          echo "shard ${{ matrix.shard }}/3 did not pass (exit status ${{ steps.run.outputs.status }}); its report is in the artifact shard${{ matrix.shard }}"
          exit 1

  merge:
    needs: shard
    if: always()
    runs-on: ubuntu-latest
    container: debian:12
    steps:
      - name: git
        run: apt-get update -q && apt-get install -y -q git ca-certificates
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
      - name: Toolchain
        run: |
          git config --global --add safe.directory "$GITHUB_WORKSPACE"
          apt-get install -y -q curl build-essential
          curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
      - name: The last good night's report
        uses: actions/cache/restore@v4
        with:
          path: baseline
          key: nightly-baseline-${{ github.run_id }}
          restore-keys: nightly-baseline-
      - name: Merge the shard reports and compare with the baseline
        id: merge
        run: |
          . "$HOME/.cargo/env"
          cargo build --release
          set +e
          ./target/release/bbr-dem crosscheck merge shard1/report.json shard2/report.json shard3/report.json --out nightly
          merged=$?
          echo "merged=$merged" >> "$GITHUB_OUTPUT"
          drift=0
          if [ -f baseline/report.json ] && [ -f nightly/report.json ]; then
            ./target/release/bbr-dem crosscheck diff baseline/report.json nightly/report.json --out nightly/diff --fail-on-drift
            drift=$?
            cat nightly/diff/diff.md >> "$GITHUB_STEP_SUMMARY"
          else
            echo "No baseline yet: this night's report becomes the first one if it passes." | tee -a "$GITHUB_STEP_SUMMARY"
          fi
          echo "drift=$drift" >> "$GITHUB_OUTPUT"
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: nightly-report
          path: nightly
          if-no-files-found: warn
      # The cache is saved under the path it is restored from (a cache's version hashes it).
      - name: Keep this report as the baseline
        id: keep
        if: steps.merge.outputs.merged == '0' && (steps.merge.outputs.drift == '0' || inputs.accept_drift)
        run: |
          mkdir -p baseline
          cp nightly/report.json baseline/report.json
      - if: steps.keep.outcome == 'success'
        uses: actions/cache/save@v4
        with:
          path: baseline
          key: nightly-baseline-${{ github.run_id }}
      - name: Fail on a FAIL row or on drift
        if: steps.merge.outputs.merged != '0' || steps.merge.outputs.drift != '0'
        run: |
          echo "merge exit status ${{ steps.merge.outputs.merged }} (0: PASS), diff exit status ${{ steps.merge.outputs.drift }} (0: no drift); see the nightly-report artifact"
          exit 1
