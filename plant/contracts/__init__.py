"""The plant contracts as data (one YAML file each: ports, units, signs, range of motion and
the step-response probe). cosim/contract.py reads them for ``exocosim check-plant`` and
docs/plant-contract.md is generated from them (cosim/contract_docs.py)."""
