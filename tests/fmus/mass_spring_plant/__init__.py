"""A 1-DOF mass-spring-damper plant package, written only to prove that fmus/python_plant.py
packs any plant package (tests/fmus/test_python_plant.py): m xdd + c xd + k x = f."""
