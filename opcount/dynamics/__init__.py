"""Stage 2, dynamics: derivations that produce a `Program`, and its numeric evaluation.

A `Program` (`opcount.dynamics.program`) is the one interface between a derivation and
everything downstream: counting, forms, repeated terms, code generation and the plant read
only the program, never the derivation that made it. A derivation must provide:

* ``dof``: the number of joints N, and ``variant``: a name for the equations used
  (``"correct"``, or the paper's ``"paper"`` moment balance);
* ``inputs``: every symbol a quantity may use that is not itself a quantity: joint states
  (``q_i``, ``qd_i``, ``qdd_i``, or with the control law ``q_des_i``, ``qd_des_i``,
  ``qdd_des_i``, ``kp_i``, ``kv_i``), parameter symbols (masses, lengths, inertial parameters,
  gravity), and trigonometric inputs;
* ``trig_inputs``: the inputs that stand for sin/cos of a joint angle (``s_i``, ``c_i``):
  free in the counts, counted apart per controller, computed from ``q_i`` by generated code;
* ``quantities``: `Quantity` objects in evaluation order, each ``symbol = expr`` with ``expr``
  a small SymPy expression (``+``, ``*``, integer powers) of inputs and earlier quantities,
  never an inlined tree; quantities no output uses are pruned;
* ``outputs``: the symbols of tau_1..tau_N, in joint order;
* per-link tags: ``Quantity.link`` is the link (1..N) a quantity belongs to; the recursive
  split gives link i's quantities to controller K_i, so a derivation that wants that split
  tags each quantity with the link whose recursion step computes it. With the control law,
  the commanded acceleration of joint i is the quantity ``u_i`` (Eq. 4).

`newton_euler.derive_program` is the planar point-mass derivation; `programs.form_program`
picks the program behind each form; `evaluate` compiles a program to a Python function.
"""
