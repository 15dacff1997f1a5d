"""The elbow device of issue 12, shared by the tests that model it.

A 1-DOF elbow assist: a velocity-controlled DC motor given as transfer functions (``G_e`` is
position per command, the motor's velocity loop over ``s``), a person as the servo-reflex arm
with 30 ms reflex delays (or any ``[human]`` table), a 2 kg mass lifted at 0.3 m (gravity
``m g l cos y``), and an ``H1`` with a lightly damped resonance at 500 rad/s.
"""

SERVO_REFLEX = {"J": 0.05, "B": 1.5, "K": 10.0, "Gp": 3.0, "Gv": 0.05, "E": 2000.0, "d1": 0.03, "d2": 0.03}
RESONANT_H1 = (0.3, 150.0, 75000.0)  # numerator of H1 over s^2 + 0.5 s + 250000


def elbow_toml(*, human: str | None = None, K: float = 10.0, geometry: str = "la = 1.0", H1=RESONANT_H1,
               H1_den=(1.0, 0.5, 250000.0), environment: str = 'type = "lifted_mass"\nm = 2.0\nl = 0.3\ny0 = 0.0',
               title: str = "Elbow assist: DC motor velocity loop, servo-reflex arm", simulation: str = "") -> str:
    """The config as TOML; ``human`` replaces the servo-reflex arm's table body, ``geometry`` is its
    line(s) for the arm's form (``la = ...`` for the linear form, ``geometry = "rotary"``)."""
    if human is None:
        arm = {**SERVO_REFLEX, "K": K}
        human = 'type = "servo_reflex"\n' + (geometry + "\n" if geometry else "") + "\n".join(
            f"{k} = {v!r}" for k, v in arm.items())
    num = ", ".join(repr(float(c)) for c in H1)
    den = ", ".join(repr(float(c)) for c in H1_den)
    return f"""title = "{title}"
model = "extender"
[extender]
type = "transfer"
G_e  = {{ num = [0.00066666667, 0.02], den = [0.0004, 0.016, 1.0, 0.0] }}
S_eh = {{ num = [0.01], den = [0.0004, 0.016, 1.0, 0.0] }}
S_en = {{ num = [0.01], den = [0.0004, 0.016, 1.0, 0.0] }}
[human]
{human}
[environment]
{environment}
[compensator]
type = "transfer"
H1 = {{ num = [{num}], den = [{den}] }}
[analysis]
excitation = "f_ext"
{simulation}"""
