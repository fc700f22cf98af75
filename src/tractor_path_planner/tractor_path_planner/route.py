"""Route: the order in which the swath lines are driven.

* ``boustrophedon``: line after line, turning at each end (neighbours: bulb turns when the
  spacing is below twice the turning radius);
* ``skip-N``: the lines in N + 1 interleaved sets, out on every (N+1)-th line and back on the
  next set, so most turns reach N + 1 lines across -- wide U-turns instead of bulbs.
"""

from __future__ import annotations

from tractor_common.errors import ScenarioError


def parse_order(text: str) -> int:
    """The N of an order: 0 for ``boustrophedon``, N for ``skip-N``."""
    if text == "boustrophedon":
        return 0
    head, _, tail = text.partition("-")
    if head == "skip" and tail.isdigit() and int(tail) >= 1:
        return int(tail)
    raise ScenarioError(f"--order: expected boustrophedon or skip-N (N >= 1), got {text!r}")


def visit_order(n_lines: int, skip: int) -> list[int]:
    """The lines 0..n_lines-1 in the order they are driven."""
    order: list[int] = []
    for k, start in enumerate(range(skip + 1)):
        lines = list(range(start, n_lines, skip + 1))
        order.extend(lines if k % 2 == 0 else reversed(lines))
    return order
