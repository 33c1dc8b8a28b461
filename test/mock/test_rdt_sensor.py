"""The emulated ATI sensor: its stream rate when stepped by the plant, and its software bias
(RDT command 0x0042: the reading at that moment becomes zero)."""

from exo_teleop.devices import rdt
from exo_teleop.devices.datagram import open_endpoint
from exo_teleop.mock.rdt_sensor import RdtSensorServer


def records(client) -> list:
    out = []
    while (got := client.recv(0.0)) is not None:
        out.append(rdt.decode_record(got[0]))
    return out


def test_stepped_sensor_streams_at_its_rate_and_biases():
    wrench = [(1.5, -2.0, 3.0, 0.1, 0.2, -0.3)]
    sensor = RdtSensorServer('hand', 0, lambda: wrench[0], rate_hz=100.0,
                             transport='inprocess', threaded=False)
    with open_endpoint('inprocess') as client:
        client.sendto(rdt.encode_request(rdt.CMD_START_REALTIME), sensor.endpoint.address)
        for k in range(1000):  # 1 s of plant steps at 1 kHz
            sensor.step(k * 1e-3)
        got = records(client)
        assert len(got) == 100  # 100 Hz, whatever the plant's rate
        assert got[0].wrench(1e6, 1e6) == wrench[0]
        client.sendto(rdt.encode_request(rdt.CMD_SET_BIAS), sensor.endpoint.address)
        sensor.step(1.0)  # takes the bias (the reading now), sends a record: zero
        wrench[0] = (2.0, -2.0, 3.0, 0.1, 0.2, -0.3)  # after the bias: 0.5 N more on x
        for k in range(1001, 1020):
            sensor.step(k * 1e-3)
        got = records(client)
        assert len(got) == 2
        assert got[0].wrench(1e6, 1e6) == (0.0,) * 6
        assert got[-1].wrench(1e6, 1e6) == (0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    sensor.close()
