"""`epr bench tradeoff --cluster local[:N]|ADDRESS`: the speed–accuracy sweep as Dask tasks.

One task is one cube-map setting ("fixed 128", "adaptive max 512"): every technique at that
setting, EPR's density variants of it, all rendered interleaved frame by frame on one worker, so
each row's "× vs MVR" is a same-device, same-run ratio; each row's error is against reference
frames that worker rendered itself on the same device. A worker keeps its OpenCL context and
compiled programs (`default_device`), its scenes and its reference frames for its whole life,
and runs one bench task at a time; it verifies the techniques on its own device before its first
timing and refuses to time a wrong result. A GPU is a Dask resource ("GPU"), as for `epr render
--cluster`. Dask is imported only when --cluster is given.
"""

from __future__ import annotations

import datetime
import os
import platform
import sys
import threading
import uuid

from epr.cluster import open_client, parse_cluster
from epr.device import default_device
from epr.errors import InputError

from epr_bench import common as bc
from epr_bench.sweep import measure_tradeoff, reference_images, worker_id

_worker_state: dict = {"scenes": {}, "refs": {}, "verified": {}}  # per worker process, for its life
_worker_lock = threading.Lock()  # one bench task at a time per worker process (one device queue)


def worker_info(device_spec) -> dict:
    """Worker side: open (and keep) this worker's device; who and what it is."""
    dev = default_device(device_spec)
    return {"worker": worker_id(), "device": dev.caps.name, "device_desc": dev.caps.describe(),
            "kind": dev.caps.kind, "host": platform.node(), "cpu_count": os.cpu_count(),
            "python": sys.version.split()[0]}


def _scene(spec: dict):
    key = (spec["reflectors"], spec["size"], tuple(spec["res"]), spec["n_frames"])
    s = _worker_state["scenes"].get(key)
    if s is None:
        s = _worker_state["scenes"][key] = bc.breakfast(spec["reflectors"], spec["size"], spec["res"],
                                                        spec["n_frames"])
    return key, s


def tradeoff_task(spec: dict, configs: dict) -> dict:
    """Worker side: one setting's configurations (MVR's among them) measured together here."""
    with _worker_lock:
        dev = default_device(spec["device"])
        skey, scene = _scene(spec)
        skey = (skey, spec["device"])  # the device this worker renders on for that spec
        res = tuple(spec["res"])
        verification = None
        if spec["verify"]:
            verification = _worker_state["verified"].get(skey)
            if verification is None:  # raises VerificationError (sent back to the driver) when wrong
                verification = _worker_state["verified"][skey] = bc.verify(scene, dev, res)
        frames = bc.frame_indices(scene.animation.frames, spec["warmup"], spec["frames"])
        timed = frames[spec["warmup"]:]
        rkey = (skey, spec["ref_res"], tuple(timed))
        refs = _worker_state["refs"].get(rkey)
        if refs is None:
            refs = _worker_state["refs"][rkey] = reference_images(scene, dev, res, timed, spec["ref_res"])
        rows = measure_tradeoff(scene, dev, res, configs, frames, spec["warmup"], refs)
        return {"rows": rows, "worker": worker_id(), "device": dev.caps.name, "verification": verification}


def _command() -> str:
    prog = os.path.basename(sys.argv[0])
    return "epr bench " + " ".join(sys.argv[1:]) if prog == "epr" else " ".join([prog, *sys.argv[1:]])


def _verify_line(worker, v) -> str:
    parts = [f"{t} agreement {100 * v[t]['agree']:.2f}%, holes {100 * v[t]['hole_frac']:.3f}%"
             for t in bc.TECHS if t in v]
    return f"verify on {worker}: " + "; ".join(parts) + f" at {v['res']}^2"


def _gpu_resource(client, infos: dict, local: bool) -> bool:
    """Whether tasks should ask for the "GPU" resource (one task per GPU at a time)."""
    if not any(i["kind"] == "gpu" for i in infos.values()):
        return False
    if local:
        return True  # open_client declared it on every local worker
    workers = client.scheduler_info().get("workers", {})
    if all("GPU" in (w.get("resources") or {}) for w in workers.values()):
        return True
    bc.stderr("tradeoff: warning: the workers' device is a GPU but not every worker declares a GPU resource "
              "(start them with `dask worker ... --resources GPU=1`); tasks are sent without one")
    return False


def run_tradeoff_on_cluster(args, res, configs: dict, groups: dict):
    """Driver side: one task per setting; the rows in the in-process order, and the environment."""
    kind, _ = parse_cluster(args.cluster)
    # a local cluster's workers pick the device the way this process does: declare a GPU if it is one
    uses_gpu = kind == "local" and default_device(args.device).caps.kind == "gpu"
    client, cluster = open_client(args.cluster, uses_gpu)
    try:
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            raise InputError("--cluster", f"no worker joined the cluster at {args.cluster!r} within 60 s") from None
        infos = client.run(worker_info, args.device)  # {address: info}; opens each worker's device now
        resources = {"GPU": 1} if _gpu_resource(client, infos, kind == "local") else None
        devices = sorted({i["device_desc"] for i in infos.values()})
        bc.stderr(f"tradeoff: {len(infos)} workers on {args.cluster}: "
                  + ", ".join(f"{i['worker']} ({i['device']})" for i in infos.values()))
        if len(devices) > 1:
            bc.stderr("tradeoff: warning: the workers' devices differ; ratios and errors are per device, but the "
                      "Pareto fronts compare times across devices")
        spec = {"reflectors": args.reflectors, "size": args.size, "res": list(res),
                "n_frames": args.warmup + args.frames, "frames": args.frames, "warmup": args.warmup,
                "ref_res": args.ref_res, "device": args.device, "verify": not args.no_verify}
        tag = uuid.uuid4().hex[:8]
        # the largest settings first, so the longest tasks do not start last
        order = sorted(groups, key=lambda g: -max(configs[k].get("max_cube_res", configs[k].get("cube_res", 0))
                                                  for k in groups[g]))
        futures = {client.submit(tradeoff_task, spec, {k: configs[k] for k in groups[g]}, pure=False,
                                 key=f"epr-tradeoff-{g.replace(' ', '_')}-{tag}", resources=resources): g
                   for g in order}
        from distributed import as_completed
        got, verified = {}, set()
        try:
            for n, fut in enumerate(as_completed(futures), 1):
                out = fut.result()  # re-raises a worker's VerificationError / DeviceError here
                if out["verification"] is not None and out["worker"] not in verified:
                    verified.add(out["worker"])
                    bc.stderr(_verify_line(out["worker"], out["verification"]))
                for r in out["rows"]:
                    got[(r["technique"], r["setting"])] = r
                bc.stderr(f"tradeoff: {futures[fut]!r} done on {out['worker']} ({out['device']}) "
                          f"[{n}/{len(futures)}]")
        finally:
            for fut in futures:
                fut.cancel()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows = [got[k] for k in configs]
    names = sorted({i["device"] for i in infos.values()})
    first = next(iter(infos.values()))
    env = {"device": "; ".join(devices), "device_name": " + ".join(names), "host": first["host"],
           "cpu_count": first["cpu_count"], "python": first["python"],
           "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
           "command": _command(), "cluster": args.cluster, "n_workers": len(infos),
           "workers": {i["worker"]: i["device_desc"] for i in infos.values()}}
    return rows, env
