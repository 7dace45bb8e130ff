# The GSR report of a quick reproduction (2 trials, a fifth of the objects), sharded: one job
# builds pmsgp, a matrix of jobs runs one shard each (`pmsgp reproduce --shard K/N`), and a last
# job merges them (`pmsgp merge`) and uploads tables.md, tables.csv and the plots as the
# `gsr-report` artifact. Every job uses the one binary, so the shards and the merge share a build.
# How long (derived from measured work, not timed on GitHub): a quick reproduction is about
# 180-190 s of attempt work on one core (108-114 s of wall on 2 quiet cores here, the dev and
# release builds, 2026-12-25, 773b650; 1,800 s of work on 2026-12-17), and its longest trial is
# 16 s, so each of 4 shards on a 4-core runner takes under a minute, after a cold release build
# of about 5 minutes.
name: GSR report

on:
  workflow_dispatch:
  push:
    branches: [main]

env:
  SHARDS: 4

jobs:
  build:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
        with:
          # git describe names the build that every shard and the merge record.
          fetch-depth: 0
      - run: cargo build --release --locked --bin pmsgp
      - uses: actions/upload-artifact@v4
        with:
          name: pmsgp
          path: target/release/pmsgp
          retention-days: 1

  shard:
    needs: build
    runs-on: ubuntu-latest
    strategy:
      fail-fast: true
      matrix:
        # 0 .. SHARDS-1 (env cannot be read here; keep the two in step).
        shard: [0, 1, 2, 3]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
        with:
          name: pmsgp
          path: bin
      # Artifacts lose the executable bit.
      - run: chmod +x bin/pmsgp
      - run: bin/pmsgp reproduce --quick --renderer cpu --shard "${{ matrix.shard }}/$SHARDS" --out "shards/${{ matrix.shard }}"
      - uses: actions/upload-artifact@v4
        with:
          name: shard-${{ matrix.shard }}
          # The artifact holds ${{ matrix.shard }}/..., so the merge job finds shards/K/.
          path: shards/
          retention-days: 1

  merge:
    needs: shard
    runs-on: ubuntu-latest
    steps:
      # merge reads the experiment and scene files the shards read, at the same paths.
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
        with:
          name: pmsgp
          path: bin
      - uses: actions/download-artifact@v4
        with:
          pattern: shard-*
          path: shards
          merge-multiple: true
      - run: chmod +x bin/pmsgp
      - run: bin/pmsgp merge shards/* --out report
      - run: cat report/tables.md >> "$GITHUB_STEP_SUMMARY"
      - uses: actions/upload-artifact@v4
        with:
          name: gsr-report
          path: |
            report/tables.md
            report/tables.csv
            report/plots/
            report/reproduce.json
            report/merge.json
