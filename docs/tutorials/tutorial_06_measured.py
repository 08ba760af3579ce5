"""
Identification from a measured, noisy test
==========================================

A force-driven test as a laboratory records it: acceleration and force channels with
units, a displacement channel, and noise. Conditioning turns the channels into x, v and
r = f - m a (every choice a parameter, reported), the mass is estimated from the test
itself, and the record is identified as a clean one would be.
"""

# %%
import blh_rs
import matplotlib.pyplot as plt

rec = blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper(), duration=5.0, dt=0.01)
test = blh_rs.Measurement.from_channels(
    t=rec.t,
    acceleration=(rec.a, "m/s^2"),
    force=(rec.f, "N"),
    displacement=(rec.x, "m"),
    mass=1.0,
    source="simulated reference test",
)
noisy = blh_rs.add_noise(test, snr_db=40, seed=3)

# %%
# Conditioning: v from the measured displacement by the Savitzky-Golay derivative.
cond = blh_rs.condition(noisy, method="displacement")
print("conditioning choices:", cond.options)
fit_noisy = blh_rs.identify(cond.x, cond.v, cond.r)
fit_clean = blh_rs.identify(rec.x, rec.v, rec.r)
print(f"eps clean {fit_clean.eps:.4f}, at 40 dB {fit_noisy.eps:.4f}")
print("largest coefficient change:", abs(fit_noisy.chebyshev - fit_clean.chebyshev).max().round(3))

# %%
# The mass from the test itself (a force-driven broad-band test), with its standard error.
broad = blh_rs.simulate(
    blh_rs.BLHParams(), blh_rs.BandLimitedNoise(std=0.5, omega_low=1.0, omega_high=30.0, seed=2), duration=20.0, dt=0.01
)
m = blh_rs.estimate_mass(
    blh_rs.add_noise(
        blh_rs.Measurement.from_channels(
            t=broad.t, acceleration=(broad.a, "m/s^2"), force=(broad.f, "N"), displacement=(broad.x, "m")
        ),
        snr_db=40,
        seed=4,
    )
)
print(m)

# %%
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(cond.x, cond.r, lw=0.6, label="conditioned, 40 dB")
ax.plot(rec.x, rec.r, lw=0.8, label="clean")
ax.set(xlabel="x [m]", ylabel="r [N]")
ax.legend()
