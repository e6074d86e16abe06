#!/usr/bin/env bash
# Smoke suite for the built wheel, run as a user would: a fresh venv with the wheel
# installed (not editable), from a temporary folder outside the checkout.
# usage: .ci/smoke.sh WHEEL
set -euo pipefail
wheel=$(realpath "$1")
repo=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
py="$work/venv/bin/python"
"$py" -m pip install --quiet --upgrade pip
"$py" -m pip install --quiet "handmodel[all] @ file://$wheel"
hm="$work/venv/bin/handmodel"
mkdir "$work/user" && cd "$work/user"
step() { echo "smoke: $*"; }

step "import and version"
"$py" -c "import handmodel, sys; print(handmodel.__version__); assert 'handmodel' in handmodel.__file__"
"$py" - <<'PY'
import handmodel, pathlib
root = pathlib.Path(handmodel.__file__).parent
assert "site-packages" in str(root), root
from handmodel._data import data_dir
names = sorted(p.name for p in data_dir().iterdir())
print("bundled:", names)
for want in ("softhand_finger.urdf", "softhand_finger.toml", "softhand_gripper.urdf",
             "auto_prior_softhand.json", "auto_prior_softhand_long.json",
             "auto_prior_openhand.json"):
    assert want in names, want
PY

step "the license ships in the wheel"
"$py" - <<'PY'
from importlib.metadata import distribution
dist = distribution("handmodel")
assert dist.metadata["License-Expression"] == "BSD-3-Clause", dist.metadata["License-Expression"]
lic = [f for f in dist.files if f.name == "LICENSE"]
assert lic, "LICENSE is not in the wheel"
assert lic[0].read_text().startswith("BSD 3-Clause License")
print("license:", lic[0])
PY

data=$("$py" -c "from handmodel._data import data_dir; print(data_dir())")
step "handmodel info on the bundled finger (URDF and model file) and the gripper"
"$hm" info "$data/softhand_finger.urdf"
"$hm" info "$data/softhand_finger.toml"
"$hm" info "$data/softhand_gripper.urdf"

step "handmodel reproduce fig3 and grasps"
"$hm" reproduce fig3 --out figs --quick --no-progress
"$hm" reproduce grasps --out figs --quick --no-progress
test -s figs/fig3.json && test -s figs/grasps.json

step "the README quickstart"
"$py" - "$repo/README.md" <<'PY'
import re, sys
text = open(sys.argv[1], encoding="utf-8").read()
section = text.split("## Quickstart", 1)[1]
block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
exec(compile(block, "README quickstart", "exec"), {})
PY

step "an estimate on a log"
"$py" - <<'PY'
import numpy as np
from handmodel import modelfile
from handmodel._data import bundled
from handmodel.sensing import logs, synthetic

model = modelfile.load(bundled("softhand_finger.toml"))
finger, elastic, r, motor = model.finger(), model.elastic(), model.transmission(), model.motor()
t = np.arange(0.0, 2.0, 1 / 100)
f = np.minimum(1.2 + 6.8 * t, 8.0)
lam = np.clip(t - 1.0, 0, 1)[:, None] * np.array([0.4, 0.25, 0.15])
q = synthetic.loaded_trajectory(finger, elastic, r, f, lam, model.gravity)
log = synthetic.synthetic_log(finger, t, q, f, model.gravity, motor=motor)
logs.write_log("grasp.csv", log)
PY
"$hm" estimate --model "$data/softhand_finger.toml" --log grasp.csv --out forces.csv
"$py" -c "
from handmodel.sensing import logs
tab = logs.read_table('forces.csv')
print('forces.csv:', tab.data.shape if hasattr(tab, 'data') else type(tab))
"
echo "smoke: all passed"
