#!/usr/bin/env python3
"""Open HTML pages in headless Chromium and judge them (issue 29: pages readable).

    pages_probe.py CHROMIUM SHOTS_DIR WIDTHxHEIGHT[,WIDTHxHEIGHT…] NAME=PAGE.html…

For each page and window size: a copy of the page with a probe script injected at the top
of its <head> is loaded with `--dump-dom`; the probe records script errors (window
`error` events, unhandled rejections, console.error) and, once the page has loaded,
writes document.documentElement.scrollWidth, the viewport's width (clientWidth and
innerWidth), scrollHeight and the elements sticking out past the viewport's right edge
into an attribute of <html>, which is read back from the dumped DOM. The page fails when
it has a script error, when scrollWidth > clientWidth (the page is wider than its
viewport: a horizontal scrollbar), or when the probe did not report (nothing judged).
Then the page itself (not the probed copy) is screenshotted at the window's width and the
page's full height into SHOTS_DIR/NAME-WIDTH.png.

Before the pages, two synthetic pages — one 2000 px wide, one whose script throws — must
both be caught: the check is shown able to fail on this machine. Exit status 1 when any
page (or the self-test) fails. Standard library only.
"""

import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ATTR = "data-pages-probe"
PROBE = r"""<script>(function(){
var errors=[];
window.addEventListener('error',function(e){
  var t=e.target;
  if(t&&t!==window&&t.tagName){errors.push('resource failed: <'+t.tagName.toLowerCase()+'> '+(t.src||t.href||''));}
  else{errors.push('error: '+(e.message||e)+(e.filename?' at '+e.filename+':'+e.lineno:''));}
},true);
window.addEventListener('unhandledrejection',function(e){errors.push('unhandled rejection: '+e.reason);});
var ce=console.error;console.error=function(){errors.push('console.error: '+Array.prototype.join.call(arguments,' '));return ce.apply(console,arguments);};
function report(){
  var d=document.documentElement,vw=d.clientWidth,wide=[];
  var all=document.body?document.body.getElementsByTagName('*'):[];
  for(var i=0;i<all.length&&wide.length<8;i++){
    var el=all[i];
    if(el.ownerSVGElement)continue;
    var r=el.getBoundingClientRect();
    if(r.right>vw+0.5&&!(el.parentElement&&el.parentElement.getBoundingClientRect().right>vw+0.5)){
      var cap=el.querySelector&&el.querySelector('caption');
      wide.push('<'+el.tagName.toLowerCase()+(el.getAttribute('class')?' class='+el.getAttribute('class'):'')+'> right edge '+Math.round(r.right)+' px'+(cap?' ("'+cap.textContent.slice(0,60)+'")':''));
    }
  }
  d.setAttribute('__ATTR__',JSON.stringify({scrollWidth:d.scrollWidth,clientWidth:vw,innerWidth:window.innerWidth,
    scrollHeight:d.scrollHeight,errors:errors,wide:wide}));
}
window.addEventListener('load',function(){setTimeout(report,50);});
})();</script>""".replace("__ATTR__", ATTR)

BASE_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--virtual-time-budget=5000",
    "--run-all-compositor-stages-before-draw",
]


def chromium(exe, args, timeout=120):
    """Run Chromium once with a fresh profile; (stdout, stderr, exit code)."""
    profile = tempfile.mkdtemp(prefix="pages-chromium-")
    try:
        p = subprocess.run(
            [exe, *BASE_FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        return p.stdout, p.stderr, p.returncode
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def inject(page):
    """The page with the probe at the top of <head> (or after the doctype)."""
    m = re.search(r"<head[^>]*>", page, re.I) or re.search(r"<!doctype[^>]*>", page, re.I)
    at = m.end() if m else 0
    return page[:at] + PROBE + page[at:]


def probe(exe, path, width, height, tmp):
    """The probe's figures for the page at `path` in a width×height window (None if silent)."""
    with open(path, encoding="utf-8") as f:
        page = f.read()
    probed = os.path.join(tmp, "probe-" + os.path.basename(path))
    with open(probed, "w", encoding="utf-8") as f:
        f.write(inject(page))
    out, err, code = chromium(exe, [f"--window-size={width},{height}", "--dump-dom", "file://" + probed])
    m = re.search(ATTR + r'="([^"]*)"', out)
    if not m:
        sys.stderr.write(f"chromium exit {code}; stderr:\n{err[-3000:]}\n")
        return None
    return json.loads(html.unescape(m.group(1)))


def screenshot(exe, path, width, height, png):
    chromium(exe, [f"--window-size={width},{height}", f"--screenshot={png}", "file://" + os.path.abspath(path)])
    return os.path.exists(png)


def verdict(fig):
    """The reasons a page fails (empty: it passes)."""
    if fig is None:
        return ["the probe did not report (page not loaded, or Chromium failed)"]
    why = [f"script error: {e}" for e in fig["errors"]]
    if fig["scrollWidth"] > fig["clientWidth"]:
        why.append(f"scrollWidth {fig['scrollWidth']} px > viewport {fig['clientWidth']} px")
        why += [f"  sticks out: {w}" for w in fig["wide"]]
    return why


def self_test(exe, tmp, width, height):
    """Both synthetic bad pages must fail: the check can fail here."""
    pages = {
        "too wide": "<!DOCTYPE html><html><head></head><body><div style='width:2000px'>x</div></body></html>",
        "script error": "<!DOCTYPE html><html><head></head><body><script>no_such_function();</script></body></html>",
    }
    ok = True
    for name, text in pages.items():
        path = os.path.join(tmp, name.replace(" ", "-") + ".html")
        with open(path, "w") as f:
            f.write(text)
        why = verdict(probe(exe, path, width, height, tmp))
        caught = bool(why) and not why[0].startswith("the probe did not report")
        print(f"self-test, {name} page: {'caught' if caught else 'NOT CAUGHT'} ({'; '.join(why) or 'passed'})")
        ok &= caught
    return ok


def main():
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    exe, shots, sizes = sys.argv[1], sys.argv[2], sys.argv[3]
    pages = [a.split("=", 1) for a in sys.argv[4:]]
    sizes = [tuple(int(x) for x in s.split("x")) for s in sizes.split(",")]
    os.makedirs(shots, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="pages-probe-")
    t0 = time.monotonic()
    failed = 0
    try:
        if not self_test(exe, tmp, *sizes[0]):
            print("FAIL: the probe does not catch a bad page on this machine")
            return 1
        print(f"{'page':<18} {'window':>9} {'scrollWidth':>11} {'viewport':>8} {'height':>7} {'errors':>6}  verdict")
        for name, path in pages:
            for w, h in sizes:
                fig = probe(exe, path, w, h, tmp)
                why = verdict(fig)
                png = os.path.join(shots, f"{name}-{w}.png")
                shot = ""
                if fig is not None:
                    full = min(max(fig["scrollHeight"], h), 16000)
                    shot = png if screenshot(exe, path, w, full, png) else "(no screenshot)"
                sw, vw = (fig["scrollWidth"], fig["clientWidth"]) if fig else ("?", "?")
                sh, ne = (fig["scrollHeight"], len(fig["errors"])) if fig else ("?", "?")
                print(f"{name:<18} {w}x{h:<4} {sw:>11} {vw:>8} {sh:>7} {ne:>6}  {'FAIL' if why else 'ok'}  {shot}")
                for line in why:
                    print(f"    {line}")
                failed += bool(why)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(pages) * len(sizes) - failed} of {len(pages) * len(sizes)} page views pass "
          f"({time.monotonic() - t0:.1f} s in Chromium)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
