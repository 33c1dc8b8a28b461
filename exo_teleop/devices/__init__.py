"""Wire protocols (MIT-mode CAN, ATI Net F/T RDT) as pure functions, and their transports."""
