"""Interoperability with other FMI tools: SSP export and external runners."""
