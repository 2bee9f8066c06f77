"""Wheel-rail contact as an FMI 2.0 co-simulation FMU (``build/contact.fmu``).

The physics, with no FMI import: :mod:`fmu_contact.contact` (Hertz law) and
:mod:`fmu_contact.irregularity` (track irregularity), which the master uses too; the FMU's
slave (``railtrack_contact.py``) is thin glue over them and computes, per contact j,
``contact[j].force`` = C_H max(0, z_w - z_r - z_0(x))^(3/2) [N] and
``contact[j].irregularity`` = z_0(x) [m] directly from its inputs (direct feedthrough).
Variable table: :mod:`fmu_contact.interface`; slave: ``railtrack_contact.py``
(``RailtrackContact``); builder: :func:`fmu_contact.build.build_contact_fmu`.
"""
