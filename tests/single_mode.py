"""Hand-derived closed form for one space-time mode (k, l >= 1) of s1 and u1.

This is the independent reference for the spectral evaluator; it shares no code with it.

Derivation.  Write Omega = k*omega, q = 2*pi*l and, for a field with coefficients
(cc, cs, sc, ss) = (a, b, c, d) of cos/sin(Omega t) x cos/sin(q y),

    field = Re[e^{i Omega t} (F+ e^{i q y} + F- e^{-i q y})],
    F+ = ((a - d) - i (b + c))/2,   F- = ((a + d) + i (b - c))/2

(check: a = 1 gives F+- = 1/2, i.e. cos(Omega t) cos(q y)).  Eq. first_order is diagonal:
W+- = (i Omega S+- + lam (S+- + U+-)) / D with D = i Omega + q^2 + lam.  Everything below is in
the paper's variables w1, s1, u1.  The turnover excess e = lam (s1 + u1 - w1) is taken from
eq. (21) itself, e = d_t w1 - d_yy w1 - d_t s1, i.e. E+- = (i Omega + q^2) W+- -
i Omega S+- (as the paper does in eq. (40)), when lam > Omega + q^2: formed as
lam (S + U - W) it would lose lam * eps to cancellation at lam = 1e12, while the identity
loses (Omega + q^2) * eps, so each form is used where it is the accurate one.  Time averages of products of two fields of one
harmonic are <Re(A e^{iOt}) Re(B e^{iOt})> = Re(A conj B)/2, and the spatial mean of
A(y) conj B(y) is A+ conj B+ + A- conj B- (l >= 1).  Hence (eqs. (23), (28))

    C2_mech   = <d_y w1 d_y s1>      = (q^2/2) Re(W+ conj S+ + W- conj S-)
    C2_chem   = <u1 e>               = (1/2) Re(E+ conj U+ + E- conj U-)
    amplitude = <f1^2 + u1^2>        = (q^2 (|S+|^2 + |S-|^2) + |U+|^2 + |U-|^2)/2
    V1(t)     = Re[v e^{iOt}],  v = -i q (-1)^l (W+ - W-)        (e^{+-iq/2} = (-1)^l)

For the second order (eq. (26), literally), with a = d_y w1 + V1 (components
i q W+ at +q, -i q W- at -q, v at 0) and b = d_y w1 - d_y s1 (components i q (W+ - S+),
-i q (W- - S-)), the time-averaged product <a b>(y) = (1/4)(A conj B + conj A B) has Fourier
coefficients
    at +q:  (v conj b_{-q} + conj v b_{+q}) / 4,
    at +2q: (a_{+q} conj b_{-q} + conj a_{-q} b_{+q}) / 4,
and likewise (1/2) <c d> with c = lam (s1 - w1) = e - lam u1 and d = 2 u1 - 3 w1 + 3 s1 (no
zero-mode component) at +2q.  <w2> is the periodic solution of -W'' + lam W = R, so
W_m = R_m / (m^2 + lam) and
    P2 = -W'(1/2) = sum_{m in {q, 2q}} 2 m Im(R_m e^{i m/2}) / (m^2 + lam),
with e^{i q/2} = (-1)^l and e^{i q} = 1.  The zero mode of R never enters.
At lam = 0, Omega = q^2 = 4 pi^2 and s1 = a sin(Omega t - q y) this gives
P2 = q^3 Omega a^2 / (2 (Omega^2 + q^4)) = 1/(4 pi) for a = sqrt(2)/(2 pi).
"""
import numpy as np


def single_mode(s_block, u_block, k, l, omega, lam):
    """(P2, C2_mech, C2_chem, amplitude) for blocks (cc, cs, sc, ss) of s1 and u1 at (k, l)."""
    Om, q = k * omega, 2 * np.pi * l

    def amps(block):
        a, b, c, d = block
        return ((a - d) - 1j * (b + c)) / 2, ((a + d) + 1j * (b - c)) / 2

    Sp, Sm = amps(s_block)
    Up, Um = amps(u_block)
    D = 1j * Om + q**2 + lam
    Wp = (1j * Om * Sp + lam * (Sp + Up)) / D
    Wm = (1j * Om * Sm + lam * (Sm + Um)) / D
    if lam <= Om + q**2:                                 # lam (s1 + u1 - w1) as it reads
        Ep, Em = lam * (Sp + Up - Wp), lam * (Sm + Um - Wm)
    else:                                                # ... or by eq. (21)
        Ep = (1j * Om + q**2) * Wp - 1j * Om * Sp
        Em = (1j * Om + q**2) * Wm - 1j * Om * Sm
    C2_mech = q**2 / 2 * (Wp * np.conj(Sp) + Wm * np.conj(Sm)).real
    C2_chem = 0.5 * (Ep * np.conj(Up) + Em * np.conj(Um)).real
    amplitude = (q**2 * (abs(Sp) ** 2 + abs(Sm) ** 2) + abs(Up) ** 2 + abs(Um) ** 2) / 2
    sign = (-1.0) ** l
    v = -1j * q * sign * (Wp - Wm)
    a_p, a_m = 1j * q * Wp, -1j * q * Wm
    b_p, b_m = 1j * q * (Wp - Sp), -1j * q * (Wm - Sm)
    R_q = (v * np.conj(b_m) + np.conj(v) * b_p) / 4
    R_2q = (a_p * np.conj(b_m) + np.conj(a_m) * b_p) / 4
    # (lam/2) <(s1 - w1)(2 u1 - 3 w1 + 3 s1)> = (1/2) <c d>
    c_p, c_m = Ep - lam * Up, Em - lam * Um
    d_p, d_m = 2 * Up - 3 * Wp + 3 * Sp, 2 * Um - 3 * Wm + 3 * Sm
    R_2q = R_2q + 0.5 * (c_p * np.conj(d_m) + np.conj(c_m) * d_p) / 4
    P2 = (2 * q * (R_q * sign).imag / (q**2 + lam)
          + 2 * (2 * q) * R_2q.imag / (4 * q**2 + lam))
    return P2, C2_mech, C2_chem, amplitude
