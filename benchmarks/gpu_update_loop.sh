#!/usr/bin/env bash
# GPU, one card, one call: what issue 10's training chunk (gpu_targets.sh step 1: the FAST
# variant, batch 4096, 512 envs, 32 updates per control step) pays per iteration of its
# update loop. On an H100 (2026-12-25, fifth session) XLA's capture of the loops as CUDA
# graphs gave +7 % (1,393 -> 1,493 and 1,428 -> 1,525 updates/s) where 3.7 % fewer kernels
# per update (b456c73) gave nothing (1,393 against 1,395): the time is in the iterations,
# not the kernels. ddpg.unroll_updates runs that many updates per iteration, with XLA's
# default flags: 4 gave +1.7 % on an H100 (1,430 against 1,406, sixth session). ROWS
# picks and orders the rows (default "u1 u4 u8 nocb"): u<N> unrolls by N; u<N>s<M> also
# unrolls the env's physics steps by M (env.substep_unroll); nocb runs unroll 1 with none
# of XLA's command buffers (plain launches: no CUDA graph to update per iteration); graph
# captures the loops at unroll 1. Each row its own
# process; the chunk compiles in 70-90 s at unroll 1 on an H100; compiled for an H100 on
# the 2-core CPU, unroll 4 and 8 compile 9 % and 26 % longer than 1 (BENCHMARKS.md).
# Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
G=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL
for r in ${ROWS:-u1 u4 u8 nocb}; do
  case $r in
    u[0-9]*s[0-9]*) n=${r#u}; n=${n%s*}; m=${r#*s}; echo "== unroll_updates $n, env.substep_unroll $m"
             timeout 240 python3 $T $FAST --set ddpg.unroll_updates=$n --set env.substep_unroll=$m \
               --out $OUT/train_$r.json 2>&1 | q 2 ;;
    u[0-9]*) echo "== unroll_updates ${r#u}"
             timeout 200 python3 $T $FAST --set ddpg.unroll_updates=${r#u} --out $OUT/train_$r.json 2>&1 | q 2 ;;
    graph) echo "== unroll_updates 1, loops as CUDA graphs"
           XLA_FLAGS=$G timeout 170 python3 $T $FAST --out $OUT/train_graph_loops.json 2>&1 | q 2 ;;
    nocb) echo "== unroll_updates 1, no command buffers"
          XLA_FLAGS=--xla_gpu_enable_command_buffer= timeout 170 python3 $T $FAST --out $OUT/train_no_command_buffers.json 2>&1 | q 2 ;;
    *) echo "ROWS: unknown row $r (allowed: u<N>, u<N>s<M>, graph, nocb)" >&2; exit 2 ;;
  esac
done
ls $OUT
