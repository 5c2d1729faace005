"""Fuzzy rule bases of the thesis's controllers (Ch. 6 and 7).

This step holds the rule counts only; membership functions and basis vectors follow with the controllers.
kappa labels per input, k joints per arm.
"""
from __future__ import annotations


def afc_rule_count(kappa: int, k: int, *, reduced: bool = True) -> int:
    """Rules fired per arm by the AFC: kappa^(5k) on the full input (q, qd, qdd, qr_dot, qr_ddot) (Sec. 6.2),
    3 kappa^(2k) after the reduction of Sec. 6.3 (three systems of 2k inputs each)."""
    return 3 * kappa ** (2 * k) if reduced else kappa ** (5 * k)


def hic_rule_count(kappa: int, k: int, *, reduced: bool = True) -> int:
    """Rules fired per arm by the HIC's fuzzy part: kappa^(4k) on (q, qd, qr_dot, qr_ddot) (Sec. 7.3),
    k kappa^k + kappa^(2k) after its reduction (7.13): one system of q per joint plus one of (q, qd)."""
    return k * kappa**k + kappa ** (2 * k) if reduced else kappa ** (4 * k)
