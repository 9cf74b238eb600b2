"""One builder for every Python plant package: packs ``plant/<name>/`` as a pythonfmu FMI 2.0
co-simulation FMU, and registers each plant package found as a built-in FMU.

Nothing here is specific to one plant; a plant says what it is in its ``fmu_table.py``.

The plant-package interface
---------------------------
A plant package (``plant/wrist/``, ``plant/sea_arm/``, or any folder with an ``__init__.py``)
imports only numpy, scipy and exudyn, its own modules with RELATIVE imports
(``from .params import WristParams``), and optionally ``cosim.errors`` inside
``try/except ImportError``, so that it runs copied inside an FMU without exocosim.

``fmu_table.py`` holds DATA only (no imports, no live objects):

``FMU_NAME``
    the built-in name (``"wrist_plant"``), also the FMU's modelName.
``CLASS_NAME`` (optional)
    the slave class, which pythonfmu makes the model identifier (binary name); default: the
    CamelCase of FMU_NAME.
``DESCRIPTION``
    what the FMU is; the build appends what the importing side needs (a CPython of the build's
    version with the ``REQUIRES`` distributions at their build-time versions) and the timing.
``REQUIRES`` (optional)
    Python distributions the importing side needs, e.g. ``("exudyn", "numpy")``.
``INPUTS``, ``OUTPUTS``
    ``(name, size, unit, description)``; ``size`` is an int n >= 1 (variables ``name[1]`` ..
    ``name[n]``, FMI 2 array style), ``None`` for a scalar ``name``, or the name of a
    STRUCTURAL parameter whose value is the size. All are Real; inputs start at 0.
``FEEDTHROUGH`` (optional)
    ``(output, input)`` pairs of port names with direct feedthrough; every other output
    depends on the state only (an empty ``dependencies`` list in ModelStructure).
``PARAMS``
    ``"module:Class"`` in the package: a frozen dataclass with ``from_mapping(values, where)``
    (unknown or bad values raise ValueError naming them), ``as_dict()`` and a static
    ``unit_of(name)`` (str, or None for dimensionless). Every ``as_dict()`` entry except the
    structural ones is an FMU parameter (variability fixed), typed from its default value
    (bool -> Boolean, int -> Integer, float -> Real).
``SETTINGS`` (optional)
    ``"module:Class"``: a frozen dataclass of solver settings, constructed as
    ``Class(**fields)``; each field is an FMU parameter typed from its default; an optional
    static ``unit_of(name)`` gives units.
``STATE_PARAMETERS``
    ``(name, size, unit, description[, start])``: the initial state as FMU parameters
    (Real, start 0.0 unless given).
``STRUCTURAL`` (optional)
    ``(name, default, description)``: build-time integers, each also a PARAMS field (the
    slave passes them to ``from_mapping`` with the other parameters) and not an FMU
    variable; a port ``size`` may name one. They become the registry's ``structural`` of the
    FMU: a scenario sets them like parameters and each value set is its own build.
``STEPPER``
    ``"module:Class"`` of the stepper.

The stepper class offers, with lists of Python floats throughout:

* ``Class.from_fmu(params, settings, start)``: build it at exitInitializationMode;
  ``settings`` is None when the table has no SETTINGS; ``start`` maps each STATE_PARAMETERS
  name to a list of floats (a scalar: a list of one).
* ``set_inputs(u)``: the inputs held over the next step, flat in INPUTS order (each vector
  as name[1..n]); the slave has checked that they are finite.
* ``advance_to(t_end)``: advance to the absolute time t_end with the inputs held.
* ``time``: the time of the current state, s (a property).
* ``outputs()``: the outputs at ``time``, flat in OUTPUTS order.
* ``close()``.
* ``Class.preview_outputs(params, start)`` (static or class method): the outputs before
  initialization (the initial state); raising ValueError leaves them unchanged (the error
  is reported at exitInitializationMode).

Errors raised by ``from_fmu`` are logged and make exitInitializationMode fail; errors raised
by ``set_inputs``, ``advance_to`` or ``outputs`` are logged with the time and make doStep
return Discard (the instance stays usable). Error reporting, logging, the finite-input check
and the check that doStep continues where the plant is live in the shared slave base class
(fmus/plant_slave.py), not in the plant.

What the build does
-------------------
It copies the package into the FMU's resources under a hash-unique package name
(``exocosim_<fmu_name>_<hash>``: the hash covers the package's sources, this builder, the
slave base class and the structural values), and the slave base class under
``<that name>_base``, so two plant FMUs, or two builds of one, never collide in
``sys.modules``. It writes a small slave script whose class derives from the base class
under the local name ``Fmi2Slave`` (pythonfmu's binary finds the class by the regular
expression ``^class (\\w+)\\(\\s*Fmi2Slave\\s*\\)\\s*:``) and carries the resolved table as
literals. pythonfmu builds the FMU in a subprocess (it imports the script and changes
``sys.path``); the build then completes modelDescription.xml, which pythonfmu 0.7 cannot:
units with their SI base-unit definitions, ``dependencies`` on every output, and the
description.
"""
