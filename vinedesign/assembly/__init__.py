"""The end-device assembly: layout (pure math), placed instances in every state, and the check."""

from vinedesign.assembly.assemble import CONTACTS, Assembly, assemble
from vinedesign.assembly.check import AssemblyReport, check_assembly, format_report
from vinedesign.device.layout import STATES, Layout, State, state

__all__ = ["CONTACTS", "STATES", "Assembly", "AssemblyReport", "Layout", "State", "assemble", "check_assembly",
           "format_report", "state"]
