# %% [markdown]
# # cobot_uk from Python: build a run, run it, read its log as a table
#
# Notebook cells in the percent format (`# %%`): VS Code, Spyder and PyCharm run them cell by
# cell, `jupytext --to notebook examples/library_use.py` makes a Jupyter notebook of them, and
# `python examples/library_use.py` runs them all. Nothing here depends on the folder it runs
# from: the scenario is the one shipped with the package (a clone's `scenarios/`, or the
# installed package's data after `pip install .`).

# %%
from cobot_uk.analysis import tracking_metrics
from cobot_uk.scenario import build_simulation, default_scenario

# %% [markdown]
# ## Build
#
# The main job's scenario (`scenarios/panda_sine.toml`): the Franka Panda with a joint module in
# every joint, an unknown 1 kg payload, link masses off by up to 10 %, Stribeck friction, every
# joint a sine. One controller, the UK law `uk-arc`, at the gains the scenario carries (pass
# `gains={...}` to change some). A scenario file of one's own: `load_scenario("my.toml")`.

# %%
scenario = default_scenario("panda", "sine")
sim = build_simulation(scenario, "uk-arc")
print("joints:", ", ".join(sim.joint_names))
path, why = sim.path()  # the compiled loop, or the Python one, and why
print(f"loop: {path} ({why})")

# %% [markdown]
# ## Run
#
# One second at the scenario's 1 kHz. The first run after an install compiles the fast kernels
# (one line on stderr, seconds); later runs load them from the cache.

# %%
result = sim.run(1.0)
m = tracking_metrics(result)
print(f"rms error {m.rms_error:.4f} deg, max {m.max_error:.3f} deg, rms current "
      f"{m.rms_current_A:.3f} A, current TV {m.current_tv_A_per_s:.3g} A/s")  # fmt: skip

# %% [markdown]
# ## The log as a table
#
# `result.table()` is the run's log as `logs/NAME.csv` holds it: every logged series, one column
# per joint, each name with its unit (`time[s]`, `q[panda_joint1][rad]`, `current[...][A]`), the
# controller's own signals too (`iota[0][-]`, `p3[2][N m]`, ...), one row per control step.
# `result.to_frame()` gives the same as a pandas DataFrame where pandas is installed
# (`pip install 'cobot_uk[pandas]'`).

# %%
table = result.table()
print(f"{result.steps} rows x {len(table)} columns")
try:
    frame = result.to_frame()
    print(frame.iloc[::200, :4])  # every 0.2 s
except ImportError as exc:  # no pandas: the dict of arrays is the same table
    frame = None
    print(exc)

# %%
joint = result.joint_names[0]
shown = [name for name in table if name.startswith(("time[", f"q_ref[{joint}]", f"q[{joint}]",
                                                    f"current[{joint}]", "iota[0]"))]  # fmt: skip
print(" ".join(f"{name:>24s}" for name in shown))
for k in range(0, result.steps, 200):  # every 0.2 s
    print(" ".join(f"{table[name][k]:24.6f}" for name in shown))
