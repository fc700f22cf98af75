"""The same fuzzy tuner built with scikit-fuzzy's ControlSystem, as a reference to check and
time ours against. scikit-fuzzy (and networkx) are test and benchmark dependencies only."""

from __future__ import annotations

from typing import Any

import numpy as np

from tractor_fuzzy_pid.fuzzy import INPUT_LIMIT, INPUT_SETS, OUTPUT_SETS, OUTPUTS, RULES


def skfuzzy_tuner(output_resolution: int = 2001) -> Any:
    """A ``ControlSystemSimulation`` with inputs ``e``, ``de`` and outputs ``kp``, ``ki``, ``kd``:
    Figs. 6-7 membership functions, Table 1 rules, min/max inference, centroid."""
    import skfuzzy
    from skfuzzy import control

    e_universe = np.linspace(-INPUT_LIMIT, INPUT_LIMIT, 601)
    z_universe = np.linspace(-1.0, 1.0, output_resolution)
    e = control.Antecedent(e_universe, "e")
    de = control.Antecedent(e_universe, "de")
    outputs = {name: control.Consequent(z_universe, name, defuzzify_method="centroid") for name in OUTPUTS}
    for variable in (e, de):
        for index, label in enumerate(INPUT_SETS):
            centre = index - INPUT_LIMIT
            variable[label] = skfuzzy.trimf(
                e_universe, [max(centre - 1, -INPUT_LIMIT), centre, min(centre + 1, INPUT_LIMIT)]
            )
    for out in outputs.values():
        out["N"] = skfuzzy.trimf(z_universe, [-1, -1, 0])
        out["Z"] = skfuzzy.trimf(z_universe, [-1, 0, 1])
        out["P"] = skfuzzy.trimf(z_universe, [0, 1, 1])
    rules = []
    for j, de_label in enumerate(INPUT_SETS):  # Table 1: rows by e', columns by e
        for i, e_label in enumerate(INPUT_SETS):
            consequents = [outputs[name][OUTPUT_SETS[RULES[name][j][i]]] for name in OUTPUTS]
            rules.append(control.Rule(e[e_label] & de[de_label], consequents))
    return control.ControlSystemSimulation(control.ControlSystem(rules))


def skfuzzy_infer(simulation: Any, e: float, e_dot: float) -> tuple[float, float, float]:
    simulation.input["e"] = e
    simulation.input["de"] = e_dot
    simulation.compute()
    return tuple(float(simulation.output[name]) for name in OUTPUTS)  # type: ignore[return-value]
