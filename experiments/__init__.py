"""Studies: workflows of several runs that one scenario cannot express (cosim/study.py), such
as paper B's demonstration recording and iterative individualization. They use the master
through cosim.api like a user's script would; cosim/ never imports this package (a scenario
names a study by class path)."""
