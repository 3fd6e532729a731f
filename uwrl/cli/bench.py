"""``make bench``: arguments, then the suites of uwrl.bench.suites; a table and outputs/bench/bench.json."""
from __future__ import annotations

import uwrl.bench.suites as _suite

import argparse
import os
from pathlib import Path
from uwrl.jsonio import dump_json  # noqa: E402
from uwrl.bench.suites import TRAIN, bench_closed_loop, bench_env, bench_obstacle, bench_raycast, bench_sb3, bench_uwrl, bench_waypoint, machine


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="make bench", description=_suite.__doc__)
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/bench.json"))
    ap.add_argument("--skip-train", action="store_true", help="env rows only")
    ap.add_argument("--skip-obstacle", action="store_true", help="no underwater obstacle env rows")
    ap.add_argument("--obstacle-only", action="store_true", help="the underwater obstacle env rows only")
    ap.add_argument("--skip-perception", action="store_true", help="no perception inference rows")
    ap.add_argument("--skip-closed-loop", action="store_true", help="no closed-loop control-rate rows")
    ap.add_argument("--closed-loop-only", action="store_true", help="the closed-loop control-rate rows only")
    ap.add_argument("--raycast-only", action="store_true", help="the raycast renderer rows only")
    ap.add_argument("--skip-pixel-dqn", action="store_true", help="no pixel-DQN learner rows")
    ap.add_argument("--pixel-dqn-only", action="store_true", help="the pixel-DQN learner rows only (uwrl.bench.pixel_dqn)")
    ap.add_argument("--skip-quad", action="store_true", help="no quadrotor rows")
    ap.add_argument("--quad-only", action="store_true", help="the quadrotor rows only (uwrl.bench.quad)")
    a = ap.parse_args(argv)
    if a.raycast_only:
        a.skip_closed_loop = a.skip_perception = a.skip_train = a.obstacle_only = True
    if a.closed_loop_only:
        a.skip_obstacle = a.skip_perception = a.skip_train = a.obstacle_only = True
    if a.pixel_dqn_only:
        a.skip_closed_loop = a.skip_obstacle = a.skip_perception = a.skip_train = a.obstacle_only = True
    if a.quad_only:
        a.skip_closed_loop = a.skip_obstacle = a.skip_perception = a.skip_train = a.skip_pixel_dqn = True
        a.obstacle_only = True
    load_before = [round(x, 2) for x in os.getloadavg()]
    rows = [] if a.obstacle_only or a.pixel_dqn_only else bench_env() + bench_waypoint()
    if not a.skip_closed_loop and (a.closed_loop_only or not a.obstacle_only):
        rows += bench_closed_loop()
    if not a.skip_obstacle and not a.raycast_only:
        rows += bench_obstacle()
    if not a.skip_obstacle:
        rows += bench_raycast()
    if not a.skip_perception and not a.obstacle_only:
        from uwrl.perception.bench import bench_perception, trained_checkpoints

        rows += bench_perception(trained_checkpoints())   # latest model.pt per experiment, else seed-0 weights
    if not a.skip_train and not a.obstacle_only:
        sb3 = bench_sb3()
        rows.append(sb3)
        for n, fast in ((1, False), (8, False), (8, True)):
            r = bench_uwrl(n, fast)
            r["ratio_to_sb3"] = r["frames_per_s"] / sb3["frames_per_s"]
            rows.append(r)
    if not a.skip_pixel_dqn and (a.pixel_dqn_only or not a.obstacle_only):
        from uwrl.bench.pixel_dqn import bench_pixel_dqn

        rows += bench_pixel_dqn()
    if not a.skip_quad and (a.quad_only or not (a.obstacle_only or a.pixel_dqn_only)):
        from uwrl.bench.quad import bench_quad

        rows += bench_quad()
    info = machine()
    info["load_avg_at_start"] = load_before   # other processes' load: the rates are only comparable when it is ~0
    a.out.parent.mkdir(parents=True, exist_ok=True)
    dump_json(a.out, {"machine": info, "train_settings": TRAIN, "rows": rows}, indent=2)
    print(f"\nuwrl bench on {info['cpu']} ({info['cores']} cores), torch {info['torch']}, "
          f"load average {load_before[0]} at start, {info['load_avg_1_5_15min'][0]} at end")
    main_rows = [r for r in rows if "updates_per_s" not in r and "skipped" not in r and "gflops" not in r]
    if main_rows:
        print(f"  {'bench':<52} {'envs':>5} {'frames/s':>10} {'ratio':>7}")
    for r in main_rows:
        ratio = next((r[k] for k in ("ratio_to_one_by_one", "ratio_to_sb3", "ratio_to_bare_render", "scaling_to_1",
                                          "ratio_to_fp32") if k in r), None)
        rate = r.get("frames_per_s", r.get("steps_per_s"))
        extra = (f"  ({r['steps_per_s_with_resets']:.0f}/s with its {r['episode_resets']} episode resets)"
                 if "steps_per_s_with_resets" in r else "")
        print(f"  {r['bench']:<52} {r.get('arms', ''):>5} {rate:>10.0f} {'' if ratio is None else f'{ratio:.2f}x':>7}{extra}")
    learner = [r for r in rows if "updates_per_s" in r or "skipped" in r]
    if learner:
        print(f"\n  {'pixel DQN learner (arm_dqn_a)':<62} {'updates/s':>10} {'frames/s':>10} {'collect':>8} "
              f"{'ratio':>7} {'GFLOP/upd':>10} {'GFLOP/s':>8} {'matmul':>7} {'bound':>7}")
        for r in learner:
            if "skipped" in r:
                print(f"  {r['bench']:<62} skipped: {r['skipped']}")
                continue
            print(f"  {r['bench']:<62} {r['updates_per_s']:>10.2f} {r['frames_per_s']:>10.1f} "
                  f"{r['collect_frames_per_s']:>8.0f} {r['ratio_to_fp32']:>6.2f}x {r['gflop_per_update']:>10.2f} "
                  f"{r['learner_gflops']:>8.1f} {r['fraction_of_matmul']:>7.0%} {r['frames_per_s_learner_bound']:>7.0f}")
        for r in rows:
            if "gflops" in r:
                print(f"  {r['bench']:<62} {r['gflops']:.1f} GFLOP/s ({r['settings']})")
        print(f"  (frames/s: the training path at {learner[0].get('updates_per_frame', 0.25)} updates per frame; "
              f"collect: the collector alone; ratio: updates/s to fp32; matmul: the learner's GFLOP/s as a share of "
              f"the fp32 matmul's; bound: the frames/s the learner alone allows at that many updates per frame)")
    print(f"written: {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
