"""The paper's maths, engine-free and compiled with numba where the control loop calls it: SE(3)
in closed form and as a value object, small dense linear algebra, the velocity and force fields,
the energy tanks, the F/T filter, and the passivity audit's energy balance."""
