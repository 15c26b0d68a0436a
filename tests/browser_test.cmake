# report_browser: the report pages of a small run and a small sweep in headless Chromium
# (tests/browser/report_browser_test.py; chromium, chromium-driver and python3-selenium come from
# scripts/setup). It is never skipped: without a browser it fails, naming what is missing.
add_test(NAME report_browser
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/browser/report_browser_test.py
                 ${PROJECT_BINARY_DIR}/bin/issmpc ${PROJECT_SOURCE_DIR}
         WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
set_tests_properties(report_browser PROPERTIES TIMEOUT 300 LABELS "browser;integration")
