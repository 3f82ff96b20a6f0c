//! Wire contract, iceoryx2 transport, clocks and recording.
