"""Peak memory of a run against its time series: the model behind batch.limits.PEAK_FACTOR.

Runs N scenarios of DURATION s at RATE Hz in one batch (after a warm-up that loads
the kernel) and prints the peak resident memory added, per run, over the time series
the run records. Optionally writes the run folder too (WRITE=1).

    python benchmarks/memory_model.py N DURATION RATE WRITE   # e.g. 1 60 10000 1
"""
import gc
import resource
import sys
from pathlib import Path

from pumactl import spec
from pumactl.batch import limits, runner
from pumactl.io import runs

n, dur, rate = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
write = sys.argv[4] == "1"
data = spec.read_yaml(Path("configs/step_noise.yaml"))
data["sim"] = {"duration": dur, "max_memory_mb": 1e6}
data["controller"]["rate"] = rate
data["disturbance"]["sample_time"] = 0.1
sc = [spec.from_dict({**data, "seed": i}) for i in range(n)]
warm = [spec.from_dict({**data, "seed": 0, "sim": {"duration": 0.01}})]
runner.run_batch(warm)
gc.collect()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out = runner.run_batch(sc)
if write:
    import tempfile
    runs.write_run(out, Path(tempfile.mkdtemp()), command=[], wall_time=lambda: 0, plots=False)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
est = limits.timeseries_mib(sc[0])
print(f"n={n} T={int(dur * rate)} time series/run {est:.0f} MiB, peak added "
      f"{peak - base:.0f} MiB, peak over time series per run {(peak - base) / (n * est):.2f}")
