#!/usr/bin/env python3
"""Physics evidence for the watchdog default: the upright's unstable pole and what a held
force does to the cart-pole of eqs 1-8 (common/src/model.rs, paper parameters) in T ms.
RK4 with a 0.1 ms step (the plant itself steps 1 ms)."""
import math
g, m_t, m_p, L = 9.8, 0.8, 0.188, 0.34

def terms(x1, x2):
    s, c = math.sin(x1), math.cos(x1)
    d = 4/3*m_t - m_p*c*c
    f1 = (m_t*g*s - m_p*L*s*c*x2*x2)/(L*d)
    b1 = c/(L*d)
    f2 = (-4/3*m_p*L*x2*x2*s + m_p*g*s*c)/d
    b2 = 4/(3*d)
    return f1, b1, f2, b2

def deriv(x, u, k):  # k: state gain of the eq-56/57 disturbance (0 case 1, 0.5 cases 2-3); time part left out
    f1, b1, f2, b2 = terms(x[0], x[1])
    return [x[1], f1 + b1*u + k*math.sin(x[0]), x[3], f2 + b2*u + k*math.sin(x[2])]

def rk4(x, u, dt, k):
    a = deriv(x, u, k)
    b = deriv([x[i]+a[i]*dt/2 for i in range(4)], u, k)
    c = deriv([x[i]+b[i]*dt/2 for i in range(4)], u, k)
    d = deriv([x[i]+c[i]*dt for i in range(4)], u, k)
    return [x[i] + (a[i]+2*b[i]+2*c[i]+d[i])*dt/6 for i in range(4)]

def hold(T_ms, u, k=0.0, x0=(0, 0, 0, 0), dt=1e-4):
    x = list(x0)
    for _ in range(round(T_ms*1e-3/dt)):
        x = rk4(x, u, dt, k)
    return x

d0 = 4/3*m_t - m_p
lam0 = math.sqrt(m_t*g/(L*d0))
lam_d = math.sqrt((m_t*g/L + 0.5*d0)/d0)  # with the k sin x1 term of eq 56 (cases 2-3)
print(f"unstable pole, case 1 (no disturbance): {lam0:.4f} /s, e-fold {1000/lam0:.1f} ms, doubling {1000*math.log(2)/lam0:.1f} ms")
print(f"unstable pole, with k sin x1 (k=0.5):   {lam_d:.4f} /s, e-fold {1000/lam_d:.1f} ms, doubling {1000*math.log(2)/lam_d:.1f} ms")
print(f"b2 at upright = {4/(3*d0):.4f} m/(s^2 N): 30 N -> {30*4/(3*d0):.2f} m/s^2; b1 = {1/(L*d0):.4f} rad/(s^2 N): 30 N -> {30/(L*d0):.1f} rad/s^2")
print()
a_brk = 30*4/(3*d0)
print("| T [ms] | cart distance, 30 N held [mm] | cart velocity [m/s] | + braking at -30 N to rest [mm] | angle [deg] | angle rate [rad/s] | growth e^(lambda T) of an angle error, unforced |")
print("|---|---|---|---|---|---|---|")
for T in [1, 2, 5, 10, 20, 50, 100, 200]:
    x = hold(T, 30.0)
    print(f"| {T} | {1000*x[2]:.2f} | {x[3]:.3f} | {1000*(x[2]+x[3]**2/(2*a_brk)):.1f} | {math.degrees(x[0]):.2f} | {x[1]:.3f} | {math.exp(lam0*T/1000):.3f} |")
