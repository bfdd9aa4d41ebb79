# %% [markdown]
# # The Python API in ten cells
#
# Run this file as a script (`python docs/tutorials/python_api.py`) or open it in Jupyter
# (VS Code and JupyterLab read the `# %%` cells). Every cell is executed by the test suite
# (tests/test_run_api.py), so what it shows is what the installed tsfault does.
#
# The idiom is that of pandas and python-control: one call returns a value with its
# numbers, its data and its figure.

# %%
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no window; in a notebook leave this out
import matplotlib.pyplot as plt

import tsfault

# %% [markdown]
# ## One run
#
# `tsfault.run` takes a built-in case (`tsfault cases` lists them) or a TOML file, and the
# same overrides as `tsfault run`: `dt`, `t_final`, `seed`, `method`, `noise_power`, `tau`.
# Example 2 of the paper is a two-link robot whose joint torques are faulted.

# %%
run = tsfault.run("ex2-s2", t_final=2.0)
print(run.metrics["status"], run.metrics["quality"])
print("fault RMSE per torque:", run.metrics["fault_rmse_by_name"], run.units["tau1"])

# %% [markdown]
# ## The data, with units
#
# `to_pandas()` gives the trajectories indexed by time; `attrs["units"]` holds the unit of
# every column.

# %%
df = run.to_pandas()
print(df[["mu_tau1", "muhat_tau1"]].tail(3))
print("units:", df.attrs["units"]["mu_tau1"], df.attrs["units"]["x3"])

# %% [markdown]
# ## Figures
#
# `plot()` returns a matplotlib Figure. Give it your own axes (`ax=`, one per fault channel)
# to place it in a larger figure.

# %%
fig = run.plot()
fig2, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
assert run.plot(ax=axes) is fig2
run.plot(kind="states")  # or "state_errors"

# %% [markdown]
# ## Keep it, and read it back
#
# `save(dir)` writes the run folder that `tsfault plot` and `read_run` read; `read_run`
# returns the same `Run` type.

# %%
folder = Path(tempfile.mkdtemp()) / "ex2"
run.save(folder)
again = tsfault.read_run(folder)
print(type(again).__name__, again.metrics["fault_rmse"] == run.metrics["fault_rmse"])
print(again.to_pandas().shape)

# %% [markdown]
# ## python-control
#
# `to_time_response` gives a `control.TimeResponseData` (time on the last axis) whose
# outputs are y, x̂, u, μ and μ̂, each row named.

# %%
from tsfault.interop.control import to_time_response  # noqa: E402

resp = to_time_response(run.result)
print(resp.output_labels)

# %% [markdown]
# ## Online, sample by sample
#
# `OnlineEstimator.from_config` builds the estimator of a file or a case for use on a live
# system: feed `(u_k, y_k)`, get `(x̂_k, μ̂_k)`. The robot's rule weights depend on the joint
# angles, which the outputs measure, so `step(u, y)` is enough.

# %%
from tsfault import OnlineEstimator  # noqa: E402

online = OnlineEstimator.from_config("ex2-s2")
print("premises from:", online.premise_source)
for k in range(100):
    xhat, muhat = online.step(run.result.u[k], run.result.y[k])
print("μ̂ after 100 samples:", muhat)
