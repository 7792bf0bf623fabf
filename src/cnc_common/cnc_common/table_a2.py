"""The identified open-loop models of the thesis's mini-CNC (Xi 2008, Appendix A, Table A.2).

y(k)/u(k) = q^-d B(q^-1)/A(q^-1) with d = 3, u the analog velocity command in V and y the table
position in mm, identified with AF-CLOE at Ts = 1 ms. A contains the integrator,
A = A1 (1 - q^-1). B lists the coefficients of q^0..q^-3 after the q^-d delay.
"""

from __future__ import annotations

from typing import Final

__all__ = ["TABLE_A2", "TABLE_A2_DELAY", "TABLE_A2_TS"]

TABLE_A2_TS: Final = 1e-3
TABLE_A2_DELAY: Final = 3

TABLE_A2: Final[dict[str, dict[str, tuple[float, ...]]]] = {
    "x": {
        "b": (0.00708911, 0.00338940, 0.00115112, 0.0),
        "a": (1.0, -1.79755510, 1.05122750, -0.25367240),
    },
    "y": {
        "b": (0.00790339, 0.00560520, 0.00014294, 0.0),
        "a": (1.0, -1.52942945, 0.64281390, -0.11338445),
    },
}
