// Runs before everything else: records console errors, uncaught exceptions (also in later
// scripts), failed resources and rejected promises, so the page's self-check can report them.
window.__report = { errors: [], update: null };
(function () {
  var r = window.__report;
  function note(msg) {
    r.errors.push(String(msg));
    if (r.update) { try { r.update(); } catch (e) { /* keep the original error */ } }
  }
  var original = console.error;
  console.error = function () {
    note('console.error: ' + Array.prototype.map.call(arguments, String).join(' '));
    return original.apply(console, arguments);
  };
  window.addEventListener('error', function (e) {
    if (e && e.target && e.target !== window && e.target.tagName) {
      note('resource failed: ' + e.target.tagName);
    } else {
      note('uncaught: ' + (e.message || 'error') + (e.lineno ? ' (line ' + e.lineno + ')' : ''));
    }
  }, true);
  window.addEventListener('unhandledrejection', function (e) { note('unhandled rejection: ' + e.reason); });
})();
