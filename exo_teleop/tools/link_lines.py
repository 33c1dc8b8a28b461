"""The teleoperation link's lines as `exo-teleop link status` and `ctl status` print them,
from the values of the bridge's `teleop_bridge: link` diagnostics."""


def describe(message: str, values: dict) -> list[str]:
    """The link's lines for `link status` and `ctl status` (from the bridge's diagnostics)."""
    lines = [f'teleop      {message}']
    state = values.get('link_state')
    if state is None:
        return lines
    peer = values.get('link_peer') or '-'
    rtt = values.get('link_rtt_ms_p50')
    rtt_text = f'{float(rtt):.2f} / {float(values["link_rtt_ms_p99"]):.2f} ms p50 / p99' \
        if rtt is not None else 'not measured'
    reason = f': {values["link_reason"]}' if values.get('link_reason') else ''
    lines.append(f'link        {state}{reason}, peer {peer}, round trip {rtt_text}')
    refused = {k[len('link_refused_'):]: v for k, v in values.items()
               if k.startswith('link_refused_') and v not in ('0', 0)}
    lines.append('refused     ' + (', '.join(f'{k} {v}' for k, v in refused.items()) or 'none'))
    days = [f'{who} {float(values[key]):.0f}' for who, key in
            (('own', 'link_cert_days_left'), ('peer', 'link_peer_cert_days_left'))
            if key in values]
    if days:
        lines.append(f'certs       days left: {", ".join(days)}')
    if values.get('link_require_signature') == 'False':
        lines.append('WARNING     signatures not required: the router ACL is the only guard')
    if values.get('link_insecure') == 'True':
        lines.append('WARNING     insecure: plaintext endpoints allowed (tests only)')
    return lines
