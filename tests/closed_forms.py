"""The report's closed forms as corrected in docs/errata.md, written out term by term.

Independent of the package code on purpose: these are the oracles the chain products must equal.
Inputs in radians, arrays of any shape; outputs (..., 4, 4) or (..., 3).
"""

from __future__ import annotations

import numpy as np

L0, L1, L2, L3, L4 = 47.0, 14.5, 25.0, 67.5, 74.5
L5, L6, L7, L8, L9 = 38.5, 31.0, 75.0, 14.5, 29.5
s, c = np.sin, np.cos
Q = np.pi / 4


def _T(R, p):
    R = np.asarray(R)
    p = np.asarray(p)
    out = np.zeros(p.shape[1:] + (4, 4))
    out[..., :3, :3] = np.moveaxis(R, (0, 1), (-2, -1))
    out[..., :3, 3] = np.moveaxis(p, 0, -1)
    out[..., 3, 3] = 1
    return out


def eq9_right_hand(t1, t3, t5):
    """To_T_BrDr6, eq 9 with R21 = s1 s35, R31 = c1 s35 and x = ... − L4 c35."""
    c35, s35 = c(t3 + t5), s(t3 + t5)
    z = np.zeros_like(t1)
    R = [[c35, z, -s35], [s(t1) * s35, c(t1), s(t1) * c35], [c(t1) * s35, -s(t1), c(t1) * c35]]
    k = L1 - L3 * s(t3) - L4 * s35
    p = [-L0 - L2 - L3 * c(t3) - L4 * c35, s(t1) * k, c(t1) * k]
    return _T(R, p)


def eq16_left_hand(t2, t4, t6):
    """To_T_BrIz6, eq 16 with z = c2(L1 + L3 s4 + L4 s46)."""
    c46, s46 = c(t4 + t6), s(t4 + t6)
    z = np.zeros_like(t2)
    R = [[c46, z, -s46], [-s(t2) * s46, c(t2), -s(t2) * c46], [c(t2) * s46, s(t2), c(t2) * c46]]
    k = L1 + L3 * s(t4) + L4 * s46
    p = [L0 + L2 + L3 * c(t4) + L4 * c46, -s(t2) * k, c(t2) * k]
    return _T(R, p)


def eq31_right_foot_rotation(t7, t9, t11, t13, t15, t17):
    a = t7 + Q
    c7, s7 = c(a), s(a)
    sa, ca = s(t11 - t13 - t15), c(t11 - t13 - t15)
    c9, s9, c17, s17 = c(t9), s(t9), c(t17), s(t17)
    return np.moveaxis(
        np.array(
            [
                [
                    c7 * c9 * c17 + s7 * sa * s17 + c7 * s9 * ca * s17,
                    c7 * c9 * s17 - s7 * sa * c17 - c7 * s9 * ca * c17,
                    -s7 * ca + c7 * s9 * sa,
                ],
                [s9 * c17 - c9 * ca * s17, s9 * s17 + c9 * ca * c17, -c9 * sa],
                [
                    s7 * c9 * c17 - c7 * sa * s17 + s7 * s9 * ca * s17,
                    s7 * c9 * s17 + c7 * sa * c17 - s7 * s9 * ca * c17,
                    c7 * ca + s7 * s9 * sa,
                ],
            ]
        ),
        (0, 1),
        (-2, -1),
    )


def eq34_36_right_ankle(t7, t9, t11, t13):
    a = t7 + Q
    c7, s7 = c(a), s(a)
    A = L7 * (s(t11) + s(t11 - t13)) + L8 * (c(t11) - c(t11 - t13))
    B = L7 * (c(t11) + c(t11 - t13)) + L8 * (-s(t11) + s(t11 - t13))
    return np.stack([s7 * A + c7 * s(t9) * B - L5, -c(t9) * B - L6, -c7 * A + s7 * s(t9) * B], axis=-1)


def eq48_left_foot_rotation(t8, t10, t12, t14, t16, t18):
    """eq 48 with R11's s_{12−14−18} read as s_{12−14−16}."""
    a = t8 - Q
    c8, s8 = c(a), s(a)
    sb, cb = s(t12 - t14 - t16), c(t12 - t14 - t16)
    c10, s10, c18, s18 = c(t10), s(t10), c(t18), s(t18)
    return np.moveaxis(
        np.array(
            [
                [
                    c8 * c10 * c18 - s8 * sb * s18 + c8 * s10 * cb * s18,
                    c8 * c10 * s18 + s8 * sb * c18 - c8 * s10 * cb * c18,
                    -s8 * cb - c8 * s10 * sb,
                ],
                [s10 * c18 - c10 * cb * s18, s10 * s18 + c10 * cb * c18, c10 * sb],
                [
                    s8 * c10 * c18 + c8 * sb * s18 + s8 * s10 * cb * s18,
                    s8 * c10 * s18 - c8 * sb * c18 - s8 * s10 * cb * c18,
                    c8 * cb - s8 * s10 * sb,
                ],
            ]
        ),
        (0, 1),
        (-2, -1),
    )


def eq50_52_left_ankle(t8, t10, t12, t14):
    a = t8 - Q
    c8, s8 = c(a), s(a)
    A = L7 * (s(t12) + s(t12 - t14)) + L8 * (-c(t12) + c(t12 - t14))
    B = L7 * (c(t12) + c(t12 - t14)) + L8 * (s(t12) - s(t12 - t14))
    return np.stack([-s8 * A + c8 * s(t10) * B + L5, -c(t10) * B - L6, c8 * A + s8 * s(t10) * B], axis=-1)


def eq55_57_pelvis_in_right_foot(t7, t9, t11, t13, t15, t17):
    a = t7 + Q
    c7, s7 = c(a), s(a)
    sa, ca = s(t11 - t13 - t15), c(t11 - t13 - t15)
    c9, s9, c17, s17 = c(t9), s(t9), c(t17), s(t17)
    br = -L5 * (c7 * s9 * ca + s7 * sa) + L6 * c9 * ca + L7 * (c(t13 + t15) + c(t15)) + L8 * (-s(t13 + t15) + s(t15))
    k = L5 * c7 * c9 + L6 * s9
    x = -s17 * br + c17 * k
    y = c17 * br + s17 * k + L9
    z = L5 * (c7 * s9 * sa - s7 * ca) - L6 * c9 * sa + L7 * (s(t13 + t15) + s(t15)) + L8 * (c(t13 + t15) - c(t15))
    return np.stack([x, y, z], axis=-1)


def eq59_pelvis_rotation_in_left_foot(t8, t10, t12, t14, t16, t18):
    """eq 59 with (1,1) = c8'c10c18 − s8's_β s18 + c8's10 c_β s18 (the sign fix)."""
    a = t8 - Q
    c8, s8 = c(a), s(a)
    sb, cb = s(t12 - t14 - t16), c(t12 - t14 - t16)
    c10, s10, c18, s18 = c(t10), s(t10), c(t18), s(t18)
    return np.moveaxis(
        np.array(
            [
                [
                    c8 * c10 * c18 - s8 * sb * s18 + c8 * s10 * cb * s18,
                    s10 * c18 - c10 * cb * s18,
                    s8 * c10 * c18 + c8 * sb * s18 + s8 * s10 * cb * s18,
                ],
                [
                    c8 * c10 * s18 + s8 * sb * c18 - c8 * s10 * cb * c18,
                    s10 * s18 + c10 * cb * c18,
                    s8 * c10 * s18 - c8 * sb * c18 - s8 * s10 * cb * c18,
                ],
                [-s8 * cb - c8 * s10 * sb, c10 * sb, c8 * cb - s8 * s10 * sb],
            ]
        ),
        (0, 1),
        (-2, -1),
    )


def eq60_62_pelvis_in_left_foot(t8, t10, t12, t14, t16, t18):
    a = t8 - Q
    c8, s8 = c(a), s(a)
    sb, cb = s(t12 - t14 - t16), c(t12 - t14 - t16)
    c10, s10, c18, s18 = c(t10), s(t10), c(t18), s(t18)
    br = L5 * (c8 * s10 * cb - s8 * sb) + L6 * c10 * cb + L7 * (c(t14 + t16) + c(t16)) + L8 * (s(t14 + t16) - s(t16))
    k = -L5 * c8 * c10 + L6 * s10
    x = -s18 * br + c18 * k
    y = c18 * br + s18 * k + L9
    z = L5 * (c8 * s10 * sb + s8 * cb) + L6 * c10 * sb - L7 * (s(t14 + t16) + s(t16)) + L8 * (c(t14 + t16) - c(t16))
    return np.stack([x, y, z], axis=-1)
