import sys, time
from playwright.sync_api import sync_playwright
url, out, wait = sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 40
with sync_playwright() as p:
    b = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
    pg = b.new_page(viewport={"width": 1600, "height": 900})
    pg.goto(url)
    time.sleep(wait)
    pg.screenshot(path=out)
    b.close()
