"""The paper's reproductions, beside the library (not its API).

* :mod:`~handmodel.paper.fig3`: the naive pseudo-inverse puts forces off the finger;
* :mod:`~handmodel.paper.fig4`: sensitivity to inclined forces and moments;
* :mod:`~handmodel.paper.grasps`: the cylinder grasps in MuJoCo (Fig. 10-11);
* :mod:`~handmodel.paper.compare`: every estimator on the same cases
  (:mod:`~handmodel.paper.cases`: the truth cases it draws);
* :mod:`~handmodel.paper.demo`: the bundled finger under a known load.

Each ``reproduce_*`` function writes its figures and numbers under a folder; the
``handmodel reproduce`` command runs them.
"""
