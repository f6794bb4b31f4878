"""The asyncio shell around GuardianService: sockets and serial ports, timers, signals, log files."""
