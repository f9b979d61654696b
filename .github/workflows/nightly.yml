# Nightly verification: the paper beam and its refinements on every engine, in shards, merged
# into one agreement report kept as an artifact.
name: nightly-crosscheck
on:
  schedule:
    - cron: "17 2 * * *"
  workflow_dispatch: {}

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
      - uses: actions/checkout@v4
      - name: Engines and toolchain
        run: |
          apt-get update -q
          DEBIAN_FRONTEND=noninteractive apt-get install -y -q yade liggghts curl build-essential ca-certificates
          curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
      - name: Cross-check shard ${{ matrix.shard }}/3
        run: |
          . "$HOME/.cargo/env"
          cargo run --release -- crosscheck compare/nightly.toml --shard ${{ matrix.shard }}/3 --out shard${{ matrix.shard }} || true
      - uses: actions/upload-artifact@v4
        with:
          name: shard${{ matrix.shard }}
          path: shard${{ matrix.shard }}

  merge:
    needs: shard
    runs-on: ubuntu-latest
    container: debian:12
    steps:
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
      - name: Toolchain
        run: |
          apt-get update -q && apt-get install -y -q curl build-essential ca-certificates
          curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
      - name: Merge the shard reports
        run: |
          . "$HOME/.cargo/env"
          cargo run --release -- crosscheck merge shard1/report.json shard2/report.json shard3/report.json --out nightly
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: nightly-report
          path: nightly
