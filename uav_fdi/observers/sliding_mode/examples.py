"""Published sliding-mode-observer examples of C. P. Tan's thesis, as printed.

The seventh-order aircraft of section 4.9 (matrices, weights, printed gains
and eigenvalues of the designs 4.9.1-4.9.6) and the VTOL aircraft of section
6.6.1 (reference notes ``sliding-mode-observers.md`` sections 2.3-2.4).  Used
by the tests and the benchmark to reproduce the thesis; "computed" values in
the notes are regression targets only.

Example
-------
>>> AC_A.shape, VT_A.shape
((7, 7), (4, 4))
"""

import numpy as np

from uav_fdi.observers.functional.discrete import hold_matrices
from uav_fdi.observers.sliding_mode.lmi import Disc, Sector, Strip

__all__ = [
    'AC_A',
    'AC_B',
    'AC_C',
    'AC_Ac',
    'AC_Mc',
    'AC_Cc',
    'W_491',
    'V_49',
    'LO_491',
    'P0_491',
    'A11S_491',
    'GL_491',
    'GN_491',
    'J',
    'THESIS',
    'VT_A',
    'vtol_sensor_fault_flight',
    'VT_B',
    'VT_C',
    'VT_M',
    'VT_Q',
    'VT_GN',
    'VT_P0',
    'VT_WSC',
    'VT_GAMMA',
    'VT_F',
    'VT_DA',
    'VT_DB',
    'VT_GN_A',
    'VT_P0_A',
    'VT_WSC_A',
    'VT_GAMMA_A',
    'VT_GN_B',
    'VT_P0_B',
    'VT_WSC_B',
    'VT_GAMMA_B',
]

# --- the seventh-order aircraft of §4.9 (notes §2.3) --------------------------------------
AC_A = np.array([
    [0, 0, 1.0, 0, 0, 0, 0],
    [0, -0.1540, -0.0042, 1.5400, 0, -0.7440, -0.0320],
    [0, 0.2490, -1.0000, -5.2000, 0, 0.3370, -1.1200],
    [0.0386, -0.9960, -0.0003, -2.1170, 0, 0.0200, 0],
    [0, 0.5000, 0, 0, -4.0000, 0, 0],
    [0, 0, 0, 0, 0, -20.0000, 0],
    [0, 0, 0, 0, 0, 0, -25.0000]])
AC_B = np.zeros((7, 2))
AC_B[5, 0], AC_B[6, 1] = 20.0, 25.0
AC_C = np.zeros((4, 7))
AC_C[0], AC_C[1] = AC_A[1], AC_A[2]          # C(2,4) = -5.2 (OCR erratum fixed)
AC_C[2, 0] = AC_C[3, 4] = 1.0
# printed canonical form (4.11)
AC_Ac = np.array([
    [-2.0722, 5.0994, 1.6893, 0, -0.1801, 0.5527, -0.6465],
    [0, 0, 0, 0, 0, -0.4607, -0.8969],
    [0, 0, 0, 0, 0, 0.9884, -0.4625],
    [0, 0.4962, 0.0226, -4.0000, 0, 0, 0],
    [0, 0.0122, -0.9159, 0, 0, 0, 0],
    [-20.1535, -3.2909, -6.9001, 0, 0.1583, -25.7219, 0.6257],
    [15.4751, 5.0661, -1.3973, 0, -0.1370, 2.3305, -20.4769]])
AC_Mc = np.zeros((7, 2))
AC_Mc[5], AC_Mc[6] = [0, 25.8356], [16.3353, -10.8242]
AC_Cc = np.zeros((4, 7))
AC_Cc[0, 5:], AC_Cc[1, 5:] = [-0.4126, -0.9109], [-0.9109, 0.4126]
AC_Cc[2, 4] = AC_Cc[3, 3] = 1.0
W_491 = np.diag([0.08] * 5 + [0.05] * 2)
V_49 = 0.2 * np.eye(4)

# §4.9.1 printed results
LO_491 = np.array([[-3.5281, -0.1519], [-1.6176, -0.2722], [0.5550, 0.8274]])
P0_491 = np.array([[1.8468, 0.4484, 0.2924, 3.3825], [0.4484, 0.2267, 0.0900, 0.4750],
                   [0.2924, 0.0900, 2.9842, -1.3817], [3.3825, 0.4750, -1.3817, 84.7829]])
A11S_491 = np.array([[-2.0722, 3.3470, 1.7488], [0, -0.8059, 0.2128], [0, 0.2855, -0.7453]])
GL_491 = np.array([
    [-0.6525, 0.6311, 0.4093, 0.2372], [-0.3623, 0.2575, 0.5380, 0.1172],
    [0.3532, 0.0269, -1.4545, -0.0707], [-0.1715, 0.1856, 0.0415, 0.0655],
    [-0.3119, -0.1570, 1.7300, 0.0415], [7.4533, -34.7365, 0.2717, -0.0983],
    [-9.6141, 27.5423, 0.2193, 0.2328]])
GN_491 = np.array([
    [-0.1305, 0.1262, 0.0819, 0.0474], [-0.0725, 0.0515, 0.1076, 0.0234],
    [0.0706, 0.0054, -0.2909, -0.0141], [-0.0343, 0.0371, 0.0083, 0.0131],
    [-0.0624, -0.0314, 0.3460, 0.0083], [1.4907, -6.9473, 0.0543, -0.0197],
    [-1.9228, 5.5085, 0.0439, 0.0466]])
J = 1j
THESIS = {
    # name: (W, design kwargs, printed lambda(A - G_l C), printed lambda(A11s), rtol, trace(X))
    "4.9.1": (W_491, {}, [-70.3606, -23.6149, -4.0551, -0.7589 + 0.9881 * J, -0.7589 - 0.9881 * J,
                          -1.9096, -1.2967], [-2.0722, -0.5273, -1.0239], 1e-3, 12.497),
    "4.9.3": (np.diag([0.8] * 3 + [0.08] * 2 + [0.05] * 2), {},
              [-89.5964, -24.8035, -4.0452, -1.5789 + 0.7111 * J, -1.5789 - 0.7111 * J,
               -1.2569 + 1.0604 * J, -1.2569 - 1.0604 * J], [-2.0722, -0.9975, -1.8643], 1e-3, 20.040),
    "4.9.4": (np.diag([0.08] * 3 + [0.8] * 2 + [0.05] * 2), {},
              [-190.4475, -30.1623, -4.4815, -0.6816 + 0.3835 * J, -0.6816 - 0.3835 * J,
               -1.9643 + 0.0463 * J, -1.9643 - 0.0463 * J], [-2.0722, -0.7535, -0.2086], 1e-3, 43.544),
    "4.9.5": (W_491, {"sliding_regions": [Disc(-2.0, 1.0), Strip(upper=-2.0)]},
              [-89.4654, -22.8376, -4.0606, -2.5796 + 0.9593 * J, -2.5796 - 0.9593 * J,
               -1.8314 + 0.3551 * J, -1.8314 - 0.3551 * J],
              [-2.0722, -2.0027 + 0.0949 * J, -2.0027 - 0.0949 * J], 1e-3, 28.704),
    "4.9.6": (W_491, {"modified": True, "error_regions": [Strip(-30.0, -2.0), Sector(45.0)]},
              [-27.4056, -19.4923, -5.0702, -4.1022, -2.4683, -2.1552, -3.3334],
              [-2.0722, -2.1582 + 0.0749 * J, -2.1582 - 0.0749 * J], 2e-3, 54.768),
}


# --- T9/T10: VTOL §6.6.1 (chapter 6 robust design) ------------------------------------------
VT_A = np.array([[-9.9477, -0.7476, 0.2632, 5.0337], [52.1659, 2.7452, 5.5532, -24.4221],
                 [26.0922, 2.6361, -4.1975, -19.2774], [0, 0, 1.0, 0]])
VT_B = np.array([[0.4422, 0.1761], [3.5446, -7.5922], [-5.5200, 4.4900], [0, 0]])
VT_C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
VT_M = VT_B[:, :1]
VT_Q = np.array([[0, 0], [0, 1.0], [1.0, 0], [0, 0]])
VT_GN = np.array([[0.1914, 2.0408, 0.5413], [2.0408, 46.4792, 9.2975],
                  [4.5304, 98.5651, 20.3670], [0.5413, 9.2975, 2.0644]])
VT_P0 = np.array([[65.4422, 5.6396, -42.5575], [5.6396, 0.7031, -4.6451],
                  [-42.5575, -4.6451, 32.5628]])
VT_WSC = np.array([-0.5952, -2.2440, -0.2799])
VT_GAMMA = 8.1968e-4

# uncertain plant (6.65)-(6.66): xi = [0.5 x2 + 2 x4; 2 u1] enters through VT_Q, i.e. A + VT_DA, B + VT_DB
VT_DA = np.zeros((4, 4))
VT_DA[2, 1], VT_DA[2, 3] = 0.5, 2.0
VT_DB = np.zeros((4, 2))
VT_DB[1, 0] = 2.0
VT_F = np.array([[0.0], [0.0], [1.0]])          # fault on sensor 3 (pitch angle)

# --- §6.6.2: secondary observer (primary = §6.6.1), filters 2 I3 and 15 I3, D_1,a = I3, gamma_0,a = 1
VT_GN_A = np.array([[5.7585, 12.7028, 20.3629], [1.6626, 5.3059, 5.7225],
                    [11.9811, 277.0349, 41.8259], [5.8418, 18.8459, 20.1989],
                    [1.3324, 3.5287, 4.6261], [3.5287, 101.3107, 12.4429],
                    [4.6261, 12.4429, 16.1556]])          # G_l,a = G_n,a (7x3, rows 5-7 = P_0,a^-1)
VT_P0_A = np.array([[129.4650, 0.0483, -37.1091], [0.0483, 0.0109, -0.0223],
                    [-37.1091, -0.0223, 10.7051]])
VT_WSC_A = np.array([0.1203, 0.0000, -0.0333])
VT_GAMMA_A = 3.5312e-4

# --- §6.6.3: single observer, A_f3 = 20 I3, D_1,b = I3, gamma_0,b = 1
VT_GN_B = np.array([[3.9403, 0.9843, 8.4998], [8.2558, 216.5491, 36.1942],
                    [28.8487, 84.1515, 68.8265], [9.1354, 14.5926, 20.7617],
                    [3.4190, 2.4941, 7.5158], [2.4941, 106.6584, 14.4692],
                    [7.5158, 14.4692, 17.5985]])          # G_l,b = G_n,b (7x3, rows 5-7 = P_0,b^-1)
VT_P0_B = np.array([[15.1803, 0.5904, -6.9684], [0.5904, 0.0335, -0.2797],
                    [-6.9684, -0.2797, 3.2628]])
VT_WSC_B = np.array([0.1931, 0.0002, -0.0500])
VT_GAMMA_B = 4.6735e-4


def vtol_sensor_fault_flight(duration_s, onset_s, switch_s, h):
    """The uncertain VTOL (6.65)-(6.66) with a pitch-sensor fault, sampled exactly (first-order hold).

    The fault ramps to 0.5 over 0.5 s from ``onset_s``, holds, and is a sine
    ``0.3 sin(2 t)`` from ``switch_s``; the inputs are ``[0.2 sin(0.7 t), 0.1 cos(1.3 t)]``.
    Returns ``(t, f, U, Y)``: times, fault, inputs and faulty measurements.

    Parameters
    ----------
    duration_s : float
        Length of the flight, s.
    onset_s : float
        Start of the fault's ramp, s.
    switch_s : float
        When the fault becomes the sine, s.
    h : float
        Sample time, s.

    Example
    -------
    >>> t, f, U, Y = vtol_sensor_fault_flight(2.0, 0.2, 1.0, 1e-2)
    >>> Y.shape, round(float(f.max()), 3)
    ((201, 3), 0.5)
    """
    t = np.arange(int(duration_s / h) + 1) * h
    f = 0.5 * np.clip((t - onset_s) / 0.5, 0, 1) * (t < switch_s) + 0.3 * np.sin(2 * t) * (t >= switch_s)
    U = np.column_stack([0.2 * np.sin(0.7 * t), 0.1 * np.cos(1.3 * t)])
    Phi, G0, G1 = hold_matrices(VT_A + VT_DA, VT_B + VT_DB, h)
    X = np.zeros((t.size, 4))
    for j in range(1, t.size):
        X[j] = Phi @ X[j - 1] + G0 @ U[j - 1] + G1 @ (U[j] - U[j - 1])
    return t, f, U, X @ VT_C.T + f[:, None] @ VT_F.T
